"""`LiveOutputs`: what the exported calibration does live (no Qt): "Try it live" (the calibrated glove
beside the mocap angles, `handcal.app.try_live_session`) and the LSL `JointAngles` stream (as `handcal stream`)."""
from __future__ import annotations

from typing import Callable

from handcal.core.errors import InputError


class LiveOutputs:
    """store: SessionStore (subject, session folder); devices: DeviceManager (the running glove and tracker);
    processing: Processing (the exported calibration, the processed DIP-PIP coupling); marker_set()."""

    def __init__(self, store, devices, processing, marker_set: Callable[[], str] = lambda: "reference"):
        self._store = store
        self._devices = devices
        self._processing = processing
        self._marker_set = marker_set
        self.try_live = None                 # handcal.app.try_live_session.TryLiveSession while "Try it live" runs
        self.angle_stream = None             # handcal.calibration.live.stream.BackgroundAngleStream while streaming

    def prepare_try_live(self):
        """(slow, ~1-2 s: call from a worker) -> handcal.app.try_live_session.TryLiveParts: the exported calibration
        and the mocap angle estimator on the whole session's geometry (`LiveGeometry.from_session`, with the
        processed DIP-PIP coupling). InputError if nothing was exported or the glove does not match it."""
        from handcal.app.try_live_session import TryLiveParts
        path = self._processing.calibration_path
        if path is None:
            raise InputError("calibration", "save the calibration first (Export page)")
        from handcal.calibration.output.calibration_file import load_calibration
        from handcal.calibration.live.live_angles import LiveAngleEstimator, LiveGeometry
        calibration = load_calibration(path)
        s, folder = self._store.subject, self._store.folder
        estimator = None
        if self._devices.tracker is not None and folder is not None:
            geometry = LiveGeometry.from_session(folder, self._marker_set())
            estimator = LiveAngleEstimator(s.hand_length_mm, s.palm_width_mm, s.side, geometry=geometry,
                                           coupling=self._processing.fitted_coupling())
        return TryLiveParts(calibration, path, estimator)

    def start_try_live(self, parts):
        """Begin "Try it live" on the running glove (and tracker, if live) with prepared parts; returns the
        TryLiveSession the page polls (`poll()` -> TryLiveView)."""
        from handcal.app.try_live_session import TryLiveSession
        self.stop_try_live()
        glove = self._devices.glove
        if glove is None:
            raise InputError("devices", "no glove is running (Devices page)")
        from handcal.devices.sensor_map import use_calibration_order
        use_calibration_order(glove, parts.calibration.get("glove"))     # the order it was calibrated in
        tracker = self._devices.tracker if parts.estimator is not None else None
        self.try_live = TryLiveSession(parts, glove, tracker)
        return self.try_live

    def stop_try_live(self) -> None:
        self.try_live = None

    def rezero_try_live(self) -> str:
        """Re-zero on the static pose held now (`handcal.calibration.live.rezero`: offsets only, from the exported calibration):
        the Try-it-live glove, and the LSL stream if one runs (its own glove history, at its next block).
        -> one line saying what was done, or why not."""
        if self.try_live is None:
            raise InputError("Try it live", "not running (nothing to re-zero)")
        text = self.try_live.rezero()
        if self.angle_stream is not None and text.startswith("re-zeroed"):
            self.angle_stream.streamer.request_rezero()
            text += "; the stream is re-zeroed too"
        return text

    def start_angle_stream(self, name: str | None = None, anonymous: bool = False) -> str:
        """Publish the calibrated glove as an LSL `JointAngles` stream (as `handcal stream`) on its own thread;
        returns the stream's name (default `handcal <subject id>`; anonymous: `handcal`, and the subject's id
        is left out of the source id and description too: `angle_stream.network_note` says what the network
        can read). InputError for a bad name or before Export."""
        from handcal.calibration.output.calibration_file import load_calibration
        from handcal.calibration.live.stream import BackgroundAngleStream
        from handcal.devices.live.lsl_clock import check_stream_name
        self.stop_angle_stream()
        path = self._processing.calibration_path
        if path is None:
            raise InputError("calibration", "save the calibration first (Export page)")
        glove = self._devices.glove
        if glove is None:
            raise InputError("devices", "no glove is running (Devices page)")
        from handcal.devices.sensor_map import use_calibration_order
        default = "handcal" if anonymous else f"handcal {self._store.subject.id}"
        name = check_stream_name(name if name else default, "stream name")
        calibration = load_calibration(path)
        use_calibration_order(glove, calibration.get("glove"))           # the order it was calibrated in
        self.angle_stream = BackgroundAngleStream(calibration, glove, name, anonymous=anonymous)
        return name

    def stop_angle_stream(self) -> None:
        stream, self.angle_stream = self.angle_stream, None
        if stream is not None:
            stream.stop()
