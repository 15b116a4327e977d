"""LSL in tests stays on the loopback interface: LSLAPICFG points at the project's config, and liblsl
really reads it (its log says so, and its effect, IPv6 disabled, shows in every outlet it makes)."""
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

CFG = Path(__file__).with_name("lsl_loopback.cfg")

CHILD = r"""
import xml.etree.ElementTree as ET
import pylsl
outlet = pylsl.StreamOutlet(pylsl.StreamInfo("cfg-probe", "Test", 1, 10, "float32", "cfg-probe-%d"))
info = ET.fromstring(outlet.get_info().as_xml())
print("v6", info.findtext("v6data_port"), info.findtext("v6service_port"), "v4", info.findtext("v4data_port"))
"""


def _ports(stdout: str):
    words = stdout.split()
    return int(words[1]), int(words[2]), int(words[4])


def test_the_config_keeps_discovery_and_data_on_127_0_0_1():
    text = CFG.read_text()
    for line in ("IPv6 = disable", "ResolveScope = machine", "MachineAddresses = {127.0.0.1}",
                 "KnownPeers = {127.0.0.1}"):
        assert line in text


def test_lslapicfg_is_set_for_tests_and_ci():
    assert Path(os.environ["LSLAPICFG"]).resolve() == CFG.resolve()
    ci = (Path(__file__).parents[1] / ".ci" / "run").read_text()
    assert 'export LSLAPICFG="$PWD/tests/lsl_loopback.cfg"' in ci


def _ipv6_loopback() -> bool:
    try:
        with socket.socket(socket.AF_INET6, socket.SOCK_STREAM) as s:
            s.bind(("::1", 0))
        return True
    except OSError:
        return False


def _child(env, n):
    proc = subprocess.run([sys.executable, "-c", CHILD % (os.getpid() * 10 + n)], capture_output=True, text=True,
                          timeout=120, env=env, cwd=str(Path(__file__).parent))
    assert proc.returncode == 0, proc.stderr
    return proc


def test_liblsl_reads_the_config_in_a_child_process():
    proc = _child(dict(os.environ), 1)
    v6_data, v6_service, v4_data = _ports(proc.stdout)
    assert (v6_data, v6_service) == (0, 0) and v4_data > 0      # "IPv6 = disable" took effect
    if "api_config" in proc.stderr:                               # liblsl logs which config it loaded
        assert f"Configuration loaded from {os.environ['LSLAPICFG']}" in proc.stderr, proc.stderr


def test_without_the_config_liblsl_uses_ipv6_too():
    # the check above can fail: without LSLAPICFG liblsl opens IPv6 ports where the machine has IPv6
    if not _ipv6_loopback():
        pytest.skip("this machine has no IPv6 loopback: the contrast cannot be shown")
    env = {k: v for k, v in os.environ.items() if k != "LSLAPICFG"}
    env["HOME"] = str(Path(__file__).parent)        # no ~/lsl_api/lsl_api.cfg to pick up
    proc = _child(env, 2)
    v6_data, _, v4_data = _ports(proc.stdout)
    assert v6_data > 0 and v4_data > 0
    assert "Configuration loaded from" not in proc.stderr


def test_this_process_runs_liblsl_with_the_config():
    import xml.etree.ElementTree as ET

    import pylsl

    outlet = pylsl.StreamOutlet(pylsl.StreamInfo("cfg-probe-inproc", "Test", 1, 10, "float32", "cfg-inproc"))
    info = ET.fromstring(outlet.get_info().as_xml())
    assert info.findtext("v6data_port") == "0" and int(info.findtext("v4data_port")) > 0


def test_pylsl_is_not_imported_until_lsl_is_used():
    code = ("import sys; import handcal.app.cli.main, handcal.calibration.live.stream, handcal.app.services.try_live_compare, handcal.app.cli.stream, "
            "handcal.devices.live.lsl_markers, handcal.devices.live.lsl_outlets, handcal.devices.live.lsl_clock; "
            "print('pylsl' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          cwd=str(Path(__file__).parents[1]))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "False"
