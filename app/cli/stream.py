"""`handcal stream CALIBRATION [--glove simulated|5dt|FILE.glove.csv] [--name NAME] [--anonymous]` (`docs/cli.md`).

The stream's name, source id and description can be read by every machine on the lab's network: a
`handcal: note:` line says what they hold; --anonymous leaves the subject's id (and the calibration
file's path) out of all three.

Opens the glove, publishes the calibrated angles as an LSL `JointAngles` stream until Ctrl-C (or
SIGTERM; both end it cleanly, exit 0) or, for a replayed file, until the file ends. A replay starts
when the first consumer connects, so nothing of the file is missed.
"""
from __future__ import annotations

import os
import re
import signal
import sys
import threading
from pathlib import Path

from handcal.core.errors import InputError


def open_glove(spec: str, calibration: dict | None = None, hid_module=None):
    """--glove value -> (a glove StreamSource, replayed file?).

    The simulated glove is the one of a simulated session when the calibration comes from one
    (glove serial SIMULATED-<seed>), so its counts fall in the calibrated ranges; it does flexions.
    A 5DT glove reads its values in the order the glove check found (calibration glove.sensor_map); a
    glove CSV already holds the corrected columns. hid_module: stands in for hidapi (tests).
    """
    if spec == "simulated":
        from handcal.devices.simulator.live import SimulatedGlove, SimulatedHand
        from handcal.devices.simulator.subject import VirtualSubject

        serial = str(((calibration or {}).get("glove") or {}).get("serial") or "")
        seed = int(serial.rsplit("-", 1)[1]) if re.fullmatch(r"SIMULATED-\d+", serial) else 0
        subj = (calibration or {}).get("subject") or {}
        subject = VirtualSubject(seed, subj.get("hand_length_mm", 190.0), subj.get("palm_width_mm", 85.0),
                                 side=subj.get("side", "right"))
        hand = SimulatedHand(subject, seed=seed, kind="flexion")
        return SimulatedGlove(hand), False
    if spec == "5dt":
        from handcal.devices.live.hid_5dt import Glove5DT, HidBackendError, enumerate_gloves

        try:
            gloves = enumerate_gloves(hid_module)
        except HidBackendError as exc:
            raise InputError("--glove 5dt", str(exc)) from None
        if not gloves:
            raise InputError("--glove 5dt", "no 5DT glove found (is it plugged in? on Linux a udev rule for "
                                            "vendor 5d70 is needed)")
        sensor_map = ((calibration or {}).get("glove") or {}).get("sensor_map") or None
        return Glove5DT(gloves[0].path, hid_module=hid_module, auto_reconnect=True, description=gloves[0].label,
                        sensor_map=sensor_map), False
    path = Path(spec)
    if not path.name.endswith(".csv"):
        raise InputError("--glove", f"{spec!r} (expected simulated, 5dt or a glove CSV file)")
    from handcal.devices.files.glove_csv import read_glove_csv
    from handcal.devices.live.replay import ReplayGlove

    return ReplayGlove(read_glove_csv(path), speed=1.0, description=f"replay of {path.name}"), True


def stream_command(calibration_path, glove_spec: str, name: str | None, anonymous: bool = False) -> int:
    from handcal.calibration.glove.apply import left_out_columns
    from handcal.calibration.output.calibration_file import load_calibration
    from handcal.calibration.live.stream import AngleStreamer, network_note, run_stream, stream_identity, stream_meta
    from handcal.devices.live.lsl_clock import LslUnavailable
    from handcal.devices.live.lsl_outlets import JointAnglesOutlet

    calibration = load_calibration(calibration_path)
    subject = calibration["subject"]["id"]
    name, source_id = stream_identity(calibration, name, anonymous)
    source, replay = open_glove(glove_spec, calibration)
    try:
        streamer = AngleStreamer(calibration, source, None, source_name=str(glove_spec))
        meta = stream_meta(calibration, source.description, anonymous)
        outlet = JointAnglesOutlet(name, streamer.columns, source.rate_hz, source_id, meta)
    except LslUnavailable as exc:
        raise InputError("pylsl", str(exc)) from None
    streamer.publish = outlet.push
    print(f"handcal: note: {network_note(calibration, name, anonymous)}", file=sys.stderr, flush=True)
    for why, cols in left_out_columns(calibration).items():
        print(f"handcal: warning: {', '.join(cols)}: NaN in every sample: {why}", file=sys.stderr, flush=True)
    who = "subject left out" if anonymous else f"subject {subject}"
    print(f"streaming {len(streamer.columns)} joint angles as LSL stream {name!r} (type JointAngles, "
          f"{source.rate_hz:g} Hz, {who}, calibration {meta['calibration']['id']}) from "
          f"{source.description}{' (simulated)' if source.simulated and not replay else ''}; Ctrl-C stops",
          flush=True)
    stop = threading.Event()
    restore_usr1 = _rezero_triggers(streamer)
    restore = catch_signals(stop)
    try:
        why = run_stream(streamer, stop, outlet=outlet, wait_for_consumer=replay,
                         say=lambda m: print(m, flush=True))
    finally:
        restore()
        restore_usr1()
        outlet.close()
    st = streamer.stats
    for sensor, n in zip(st.flag_sensors, st.out_of_range):
        if n:
            print(f"handcal: warning: {sensor}: {n} of {st.published} samples outside the raw range seen while "
                  "calibrating (converted anyway, as apply does)", file=sys.stderr)
    print(st.summary(), flush=True)
    if why not in ("stopped", "finished"):
        print(f"handcal: glove: {why}", file=sys.stderr)
        return 1
    return 0


def _rezero_triggers(streamer) -> None:
    """Re-zero at the operator's request (the subject holds the static pose): Enter on the terminal, or SIGUSR1
    (`kill -USR1 <pid>`, for a stream run from a script; Windows has no SIGUSR1: Enter only, and the line
    printed says so). The outcome is one line on stdout. -> restore()."""
    streamer.on_rezero = lambda text: print(f"handcal: {text}", flush=True)
    how = []
    restore = lambda: None      # noqa: E731
    if threading.current_thread() is threading.main_thread() and hasattr(signal, "SIGUSR1"):
        old = signal.signal(signal.SIGUSR1, lambda *_: streamer.request_rezero())
        restore = lambda: signal.signal(signal.SIGUSR1, old)      # noqa: E731
        how.append(f"kill -USR1 {os.getpid()}")
    if sys.stdin is not None and sys.stdin.isatty():
        def read_keys():
            for _ in sys.stdin:
                streamer.request_rezero()
        threading.Thread(target=read_keys, name="rezero-keys", daemon=True).start()
        how.insert(0, "press Enter")
    if how:
        print("re-zero on the static pose: " + " or ".join(how) + " while the subject holds it still", flush=True)
    elif not hasattr(signal, "SIGUSR1"):         # Windows, run from a script: Enter is the only trigger there
        print("re-zero on the static pose: not available (it needs Enter on a terminal; this platform has no "
              "SIGUSR1)", flush=True)
    return restore


def catch_signals(stop: threading.Event):
    """SIGINT and SIGTERM set `stop` (main thread only); returns a function restoring the handlers."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    old = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        old[sig] = signal.signal(sig, lambda *_: stop.set())

    def restore():
        for sig, handler in old.items():
            signal.signal(sig, handler)

    return restore
