"""The command line as a new user meets it: its version, validation that matches the help, one
JSON error object with ``--json``, the hints of a photo given where a state is expected and of a
hand-written state file, a busy port, a JSON file's group, and the compile progress line."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from physics import table_state

ROOT = Path(__file__).resolve().parents[2]


def state_file(tmp_path, name="state.txt", **balls):
    arr = np.full((16, 2), np.nan)
    for i, xy in balls.items():
        arr[int(i[1:])] = xy
    path = tmp_path / name
    table_state.write(path, arr)
    return str(path)


def test_version(capsys):
    assert main(["--version"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("poolbot ") and out.split()[1][0].isdigit()
    with pytest.raises(SystemExit) as exit_:  # also among other options, through argparse
        main(["--version", "plan"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out == out


def test_an_angle_in_degrees_without_degrees_is_refused_with_the_suggestion(tmp_path, capsys):
    path = state_file(tmp_path, b0=(0.5, 0.5), b1=(1.0, 0.5))
    assert main(["simulate", path, "--angle", "90"]) == 2
    err = capsys.readouterr().err
    assert "more than a full turn" in err and "--degrees" in err


def test_simulate_says_foul_when_nothing_is_hit(tmp_path, capsys):
    # Straight across the table from x = 0.3 misses ball 1; along +x it hits it.
    path = state_file(tmp_path, b0=(0.3, 0.3), b1=(1.5, 0.3))
    assert main(["simulate", path, "--angle", "90", "--degrees", "--power", "1"]) == 0
    out = capsys.readouterr().out
    assert "first contact: none" in out and "foul: nothing hit" in out
    assert main(["simulate", path, "--angle", "0", "--power", "1"]) == 0
    assert "foul" not in capsys.readouterr().out


def test_simulate_on_a_photo_points_to_detect(tmp_path, capsys):
    photo = tmp_path / "table.png"
    photo.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(64))
    assert main(["simulate", str(photo), "--angle", "0"]) == 2
    err = capsys.readouterr().err
    assert "is a photo" in err and "poolbot detect" in err
    assert ".jpg/.png name" not in err


def test_a_hand_written_state_files_error_gives_no_camera_advice(tmp_path, capsys):
    path = state_file(tmp_path, b0=(0.5, 0.5), b1=(1.0, 0.5))
    lines = Path(path).read_text().splitlines()
    lines[1] = "2.5, 0.5"  # ball 1 off the table
    Path(path).write_text("\n".join(lines) + "\n")
    assert main(["simulate", path, "--angle", "0"]) == 2
    err = capsys.readouterr().err.lower()
    assert "off the table" in err and "hint:" in err
    for camera_word in ("camera", "lighting", "glare"):
        assert camera_word not in err


@pytest.mark.parametrize("argv, needle", [
    (["render", "S", "-o", "x.png", "--light", "-3"], "--light -3"),
    (["render", "S", "-o", "x.png", "--elevation", "10"], "--elevation 10"),
    (["render", "S", "-o", "x.png", "--width", "20"], "--width 20"),
])  # fmt: skip
def test_render_checks_its_options_as_the_help_says(tmp_path, capsys, argv, needle):
    path = state_file(tmp_path, b0=(0.5, 0.5))
    argv = [path if a == "S" else str(tmp_path / a) if a == "x.png" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and "hint:" in err
    assert not (tmp_path / "x.png").exists()


def test_json_errors_are_one_object_on_stdout(tmp_path, capsys):
    path = state_file(tmp_path, b0=(0.5, 0.5))
    cases = [
        ["simulate", path, "--angle", "0", "--speed", "-1", "--json"],  # bad value
        ["simulate", str(tmp_path / "missing.txt"), "--angle", "0", "--json"],  # no file
        ["simulate", path, "--json"],  # argparse: --angle missing
        ["render", path, "-o", str(tmp_path / "x.png"), "--light", "-3", "--json"],
    ]
    for argv in cases:
        assert main(argv) == 2, argv
        captured = capsys.readouterr()
        error = json.loads(captured.out)
        assert set(error) == {"error", "detail", "hint"}, argv
        assert error["detail"] and error["hint"], argv
        assert captured.err == "", argv


def test_a_busy_port_exits_2_with_a_hint(tmp_path, capsys):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        rc = main(["serve", "--port", str(port), "--no-warm", "--data", str(tmp_path / "d")])
    assert rc == 2
    captured = capsys.readouterr()
    assert "in use" in captured.err and f"--port {port + 1}" in captured.err
    assert "dashboard" not in captured.out  # nothing announced before the check


def test_plan_honours_the_json_files_group(tmp_path):
    from app.cli.plan import file_group
    from physics.errors import BadInput

    state = {"balls": [[0.5, 0.5], [1.0, 0.5]] + [None] * 14, "group": "stripes"}
    path = tmp_path / "state.json"
    path.write_text(json.dumps(state))
    assert file_group(str(path)) == "stripes"
    path.write_text(json.dumps({"balls": state["balls"]}))
    assert file_group(str(path)) is None
    path.write_text(json.dumps({**state, "group": "spots"}))
    with pytest.raises(BadInput, match="unknown group"):
        file_group(str(path))


def _simulate(state, cache):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "POOLBOT_JAX_CACHE": str(cache)}
    return subprocess.run([sys.executable, "-m", "app.cli", "simulate", state, "--angle", "0"],
                          capture_output=True, text=True, env=env, cwd=ROOT, timeout=600)


def test_a_cold_run_says_it_compiles_and_a_second_process_is_warm(tmp_path):
    from app.cli.progress import MESSAGE

    state = state_file(tmp_path, b0=(0.5, 0.5), b1=(1.0, 0.5))
    cold = _simulate(state, tmp_path / "cache")
    assert cold.returncode == 0, cold.stderr
    assert MESSAGE in cold.stderr
    assert any((tmp_path / "cache").iterdir()), "nothing was kept in the compile cache"
    warm = _simulate(state, tmp_path / "cache")
    assert warm.returncode == 0, warm.stderr
    assert MESSAGE not in warm.stderr, warm.stderr
    assert warm.stdout == cold.stdout


def test_the_servers_certificate_is_made_once_and_kept(tmp_path):
    from app.cli import tls

    first = tls.server_certificate(tmp_path, ["192.168.1.20"])
    assert first.made and first.cert.is_file() and first.key.is_file()
    assert first.key.stat().st_mode & 0o077 == 0, "the private key is readable by others"
    assert len(first.fingerprint.split(":")) == 32  # SHA-256, as a browser shows it
    again = tls.server_certificate(tmp_path, ["192.168.1.20"])
    assert not again.made and again.fingerprint == first.fingerprint
    moved = tls.server_certificate(tmp_path, ["192.168.1.21"])  # a new address: a new one
    assert moved.made and moved.fingerprint != first.fingerprint


def test_https_needs_both_cert_and_key_or_neither(tmp_path, capsys):
    """The options' mistakes are told before anything else is checked: here the port is taken
    by another listener too (CI once ran this beside a server on the default port)."""
    import socket

    data = str(tmp_path / "d")
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = str(taken.getsockname()[1])
        rc = main(["serve", "--https", "--cert", str(tmp_path / "c.pem"), "--no-warm",
                   "--data", data, "--port", port])  # fmt: skip
        assert rc == 2 and "go together" in capsys.readouterr().err
        rc = main(["serve", "--cert", "c.pem", "--key", "k.pem", "--no-warm", "--data", data,
                   "--port", port])  # fmt: skip
        assert rc == 2 and "add --https" in capsys.readouterr().err
        rc = main(["serve", "--no-warm", "--data", data, "--port", port])
        assert rc == 2 and "in use" in capsys.readouterr().err


def test_serve_https_answers_over_tls_with_the_printed_fingerprint(tmp_path):
    import hashlib
    import ssl
    import time

    import httpx

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    server = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve", "--https", "--no-warm", "--port", str(port),
         "--data", str(tmp_path / "data")],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env, cwd=ROOT)  # fmt: skip
    try:
        lines = []
        while not any("camera page" in line for line in lines):
            line = server.stdout.readline()
            assert line, "serve ended: " + "".join(lines)
            lines.append(line)
        while not lines[-1].startswith("poolbot: on the phone"):
            lines.append(server.stdout.readline())
        text = "".join(lines)
        assert f"https://127.0.0.1:{port}/camera" in text
        fingerprint = lines[-2].split()[-1]
        assert len(fingerprint.split(":")) == 32, lines[-2]
        deadline = time.monotonic() + 60
        while True:
            try:
                answer = httpx.get(f"https://127.0.0.1:{port}/api/status", verify=False,
                                   timeout=5)
                break
            except httpx.TransportError:
                assert time.monotonic() < deadline, "no answer over https"
                time.sleep(0.3)
        assert answer.status_code == 200
        assert answer.json()["tls"]["fingerprint"] == fingerprint
        der = ssl.PEM_cert_to_DER_cert(ssl.get_server_certificate(("127.0.0.1", port)))
        served = hashlib.sha256(der).hexdigest().upper()
        assert fingerprint.replace(":", "") == served, "the printed fingerprint is not served"
        with pytest.raises(httpx.TransportError):  # plain http is not answered
            httpx.get(f"http://127.0.0.1:{port}/api/status", timeout=5)
    finally:
        server.terminate()
        server.wait(timeout=30)
