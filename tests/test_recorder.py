"""The recorder over real loopback UDP: what is kept, what is rejected, crashes, CLI errors."""

from __future__ import annotations

import io
import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from watchdemo.cli import main
from watchdemo.core.errors import UserError
from watchdemo.core.placement import Placement
from watchdemo.record import protocol
from watchdemo.record.pairing import parse_allow
from watchdemo.record.recorder import Recorder, RecorderStatus, StatusPrinter
from watchdemo.record.session_io import read_session

WATCHDEMO = [sys.executable, "-m", "watchdemo.cli"]


def sample_rows(n: int, seed: int = 0) -> np.ndarray:
    """``n`` valid datagram rows with random values and a watch clock that runs forward."""
    rng = np.random.default_rng(seed)
    rows = rng.normal(size=(n, 28)).astype(np.float32)
    rows[:, protocol.IMU_INDEX["dt"]] = rng.uniform(0.004, 0.02, n)
    quat = rng.normal(size=(n, 4))
    rows[:, 5:9] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    clock = 10 * 3600 + np.cumsum(rows[:, 0].astype(float))
    rows[:, 1], rows[:, 2] = clock // 3600, (clock % 3600) // 60
    rows[:, 3], rows[:, 4] = clock % 60 // 1, (clock % 1) * 1e9
    return rows


def udp_sender(host: str = "127.0.0.1") -> socket.socket:
    """A UDP socket bound to ``host`` (any free port): a sender with a source address of its own."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((host, 0))
    return sock


class RecorderThread:
    """A :class:`Recorder` on a free loopback port, running in a thread until stopped; its status lines kept."""

    def __init__(self, out: Path, audio: bool = False, allow=(), **metadata):
        self.recorder = Recorder(
            out, metadata, host="127.0.0.1", port=0, audio_port=0 if audio else None, allow=allow, flush_interval_s=0.05
        )
        self.stop_event = threading.Event()
        self.lines: list[str] = []
        run = {"stop": self.stop_event, "on_status": lambda status: self.lines.append(status.line())}
        self.thread = threading.Thread(target=self.recorder.run, kwargs=run)
        self.thread.start()
        self.sender = udp_sender()

    def send(self, datagram: bytes, audio: bool = False, sender: socket.socket | None = None) -> None:
        (sender or self.sender).sendto(datagram, self.recorder.audio_address if audio else self.recorder.imu_address)

    def stop(self):
        time.sleep(0.2)  # let the last datagrams arrive
        self.stop_event.set()
        self.thread.join(timeout=10)
        self.sender.close()
        return read_session(self.recorder.path)


def test_decoded_samples_equal_what_was_sent(tmp_path):
    rows = sample_rows(400)
    placement = Placement(shoulder=(0.1, 0.2, 0.5), facing_rad=0.3)
    rec = RecorderThread(tmp_path / "s.mcap", subject="ada", upper_arm_m=0.3, placement=placement.to_dict())
    for row in rows:
        rec.send(protocol.encode_imu(row))
    data = rec.stop()
    np.testing.assert_array_equal(data.fields, rows)
    assert data.fields.dtype == np.float32 and data.receive_time_ns.dtype == np.int64
    assert np.all(np.diff(data.receive_time_ns) >= 0)
    assert data.complete and data.metadata["complete"] is True
    assert data.metadata["subject"] == "ada" and data.metadata["upper_arm_m"] == 0.3
    assert data.placement == placement
    assert data.metadata["accepted"] == 400 and sum(data.metadata["rejected"].values()) == 0
    assert data.metadata["clock_backwards"] == 0
    assert data.channels["/watch/imu"].messages == 400 and data.channels["/watch/imu"].schema == "watchdemo.WatchImu"
    # A finalised file has a valid summary and index, as indexed MCAP readers (Foxglove) expect.
    with open(tmp_path / "s.mcap", "rb") as stream:
        reader = make_reader(stream)
        counts = reader.get_summary().statistics.channel_message_counts
        decoded = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=["/watch/imu"])]
    assert sorted(counts.values())[-2:] == [400, 400]
    assert [d["gyro_x"] for d in decoded] == rows[:, protocol.IMU_INDEX["gyro_x"]].tolist()


def test_every_malformed_kind_is_rejected_counted_and_kept_out(tmp_path):
    rows = sample_rows(6, seed=1)
    good = [protocol.encode_imu(row) for row in rows]
    def bad(name, value):
        row = rows[0].copy()
        row[protocol.IMU_INDEX[name]] = value
        return protocol.encode_imu(row)

    malformed = {
        "size": [b"", good[0][:111], good[0] + b"\0", bytes(2048)],
        "nonfinite": [bad("gyro_y", math.nan), bad("pressure", math.inf), bad("dt", -math.inf)],
        "quaternion": [bad("rotvec_w", 3.0), protocol.encode_imu(np.zeros(28))],
        "dt": [bad("dt", -0.5), bad("dt", 1.01)],
    }
    rec = RecorderThread(tmp_path / "s.mcap", audio=True)
    for i, datagram in enumerate(good):
        rec.send(datagram)
        for kind in malformed.values():
            if i < len(kind):
                rec.send(kind[i])
    rec.send(bytes(100), audio=True)
    data = rec.stop()
    np.testing.assert_array_equal(data.fields, rows)
    expected = {reason: len(items) for reason, items in malformed.items()}
    assert data.metadata["rejected"] == {**expected, "audio_size": 1, "foreign_source": 0}
    assert data.metadata["accepted"] == len(rows)
    assert "/watch/audio_raw" not in data.channels


def test_the_first_valid_sender_is_paired_and_other_senders_are_rejected_and_counted(tmp_path):
    rows = sample_rows(300, seed=5)
    valid = [protocol.encode_imu(row) for row in rows]
    rec = RecorderThread(tmp_path / "s.mcap")
    other_host, other_port = udp_sender("127.0.0.2"), udp_sender("127.0.0.1")  # another machine; another program here
    rec.send(b"garbage", sender=other_host)  # garbage pairs nothing: it is counted as what it is
    for i, datagram in enumerate(valid):
        rec.send(datagram)
        if i >= 1:  # once the watch is paired, both intruders send datagrams that would pass as the watch's
            rec.send(valid[-i], sender=other_host)
            rec.send(valid[i - 1], sender=other_port)
    time.sleep(0.3)  # a status line or more with the intruders in it
    rec.send(b"late garbage", sender=other_port)
    watch = "127.0.0.1:%d" % rec.sender.getsockname()[1]
    data = rec.stop()
    np.testing.assert_array_equal(data.fields, rows)  # every datagram of the paired sender, and no other
    assert data.metadata["paired"] == {"imu": watch}
    assert data.metadata["rejected"]["foreign_source"] == 2 * (len(valid) - 1) + 1
    assert data.metadata["rejected"]["size"] == 1 and data.metadata["accepted"] == len(valid)
    shown = [line for line in rec.lines if f"foreign_source {2 * (len(valid) - 1)}" in line]
    assert shown and f"from {watch}" in shown[0]
    for sock in (other_host, other_port):
        sock.close()


def test_allow_takes_only_the_senders_named_from_the_first_datagram(tmp_path):
    rows = sample_rows(40, seed=6)
    watch, same_host_other_port, elsewhere = udp_sender("127.0.0.2"), udp_sender("127.0.0.2"), udp_sender("127.0.0.1")
    allow = parse_allow("127.0.0.3,127.0.0.2:%d" % watch.getsockname()[1])
    rec = RecorderThread(tmp_path / "s.mcap", allow=allow)
    for row in rows:
        datagram = protocol.encode_imu(row)
        rec.send(datagram, sender=elsewhere)  # sent first, still refused
        rec.send(datagram, sender=same_host_other_port)
        rec.send(datagram, sender=watch)
    data = rec.stop()
    np.testing.assert_array_equal(data.fields, rows)
    assert data.metadata["rejected"]["foreign_source"] == 2 * len(rows)
    assert data.metadata["allow"] == ["127.0.0.3", "127.0.0.2:%d" % watch.getsockname()[1]]
    assert data.metadata["paired"] == {"imu": "127.0.0.2:%d" % watch.getsockname()[1]}
    for sock in (watch, same_host_other_port, elsewhere):
        sock.close()


def test_audio_pairs_its_own_port_on_the_watch_host(tmp_path):
    tone = protocol.encode_audio(np.arange(1024, dtype=np.int16))
    rec = RecorderThread(tmp_path / "s.mcap", audio=True)
    app_audio, other_host = udp_sender("127.0.0.1"), udp_sender("127.0.0.2")
    rec.send(protocol.encode_imu(sample_rows(1)[0]))  # the IMU stream pairs the host
    time.sleep(0.05)
    for sender in (other_host, app_audio, rec.sender, app_audio):  # another host; the app's audio socket; its IMU one
        rec.send(tone, audio=True, sender=sender)
    data = rec.stop()
    assert data.metadata["audio_datagrams"] == 2 and data.metadata["rejected"]["foreign_source"] == 2
    assert data.metadata["paired"]["audio"] == "127.0.0.1:%d" % app_audio.getsockname()[1]
    for sock in (app_audio, other_host):
        sock.close()


def test_clock_going_backwards_is_flagged_not_dropped(tmp_path):
    rows = sample_rows(10, seed=2)
    rows[[4, 7]] = rows[[7, 4]]  # out of order, as UDP may deliver
    rec = RecorderThread(tmp_path / "s.mcap")
    for row in rows:
        rec.send(protocol.encode_imu(row))
    data = rec.stop()
    assert len(data.fields) == 10
    assert data.metadata["clock_backwards"] == 2  # 7 -> 5 and 6 -> 4


def test_audio_datagrams_are_kept_verbatim_with_sample_times(tmp_path):
    tone = (1000 * np.sin(np.arange(3 * 1024) / 10)).astype(np.int16)
    rec = RecorderThread(tmp_path / "s.mcap", audio=True)
    for chunk in np.split(tone, 3):
        rec.send(protocol.encode_audio(chunk), audio=True)
    data = rec.stop()
    np.testing.assert_array_equal(data.audio, tone)
    assert data.audio_time_ns.shape == tone.shape
    assert np.all(np.diff(data.audio_time_ns[:1024]) > 0)
    assert data.metadata["audio_datagrams"] == 3


def start_cli_recorder(out: Path, port: int, *extra: str) -> subprocess.Popen:
    """``watchdemo record`` as a process; returns once it is listening."""
    process = subprocess.Popen(
        [*WATCHDEMO, "record", "--out", str(out), "--host", "127.0.0.1", "--port", str(port), "--quiet", *extra],
        stderr=subprocess.PIPE,
        text=True,
    )
    line = process.stderr.readline()
    assert "listening on 127.0.0.1:" in line, line + process.stderr.read()
    return process


def send_paced(port: int, rows: np.ndarray, rate_hz: float) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        start = time.perf_counter()
        for i, row in enumerate(rows):
            time.sleep(max(0.0, start + i / rate_hz - time.perf_counter()))
            sock.sendto(protocol.encode_imu(row), ("127.0.0.1", port))


def test_sigkill_loses_at_most_the_last_second(tmp_path, free_udp_port):
    rate_hz = 100.0
    rows = sample_rows(300, seed=3)
    out = tmp_path / "killed.mcap"
    process = start_cli_recorder(out, free_udp_port, "--subject", "kim")
    rows[:, 0] = 0.01
    send_paced(free_udp_port, rows, rate_hz)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=10)
    data = read_session(out)
    assert not data.complete
    kept = len(data.fields)
    assert len(rows) - rate_hz * 1.0 <= kept <= len(rows)
    np.testing.assert_array_equal(data.fields, rows[:kept])
    assert data.metadata["subject"] == "kim"  # written at the start
    assert 0 < data.metadata["accepted"] <= kept  # from the last status message
    # inspect reads it too, and says it was cut short
    result = subprocess.run([*WATCHDEMO, "inspect", str(out)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert "cut short" in result.stdout and f"samples      {kept}" in result.stdout


def test_sigterm_finalises_the_file(tmp_path, free_udp_port):
    rows = sample_rows(50, seed=4)
    out = tmp_path / "s.mcap"
    process = start_cli_recorder(out, free_udp_port)
    send_paced(free_udp_port, rows, 500.0)
    time.sleep(0.3)
    process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=10) == 0
    assert "accepted 50" in process.stderr.read()
    data = read_session(out)
    assert data.complete and data.metadata["accepted"] == 50
    np.testing.assert_array_equal(data.fields, rows)


def test_record_allow_keeps_the_watch_and_rejects_the_rest(tmp_path, free_udp_port, capsys):
    rows = sample_rows(30, seed=7)
    watch, intruder = udp_sender("127.0.0.2"), udp_sender("127.0.0.1")
    source = "127.0.0.2:%d" % watch.getsockname()[1]
    process = start_cli_recorder(tmp_path / "s.mcap", free_udp_port, "--allow", source)
    for row in rows:
        for sender in (intruder, watch):
            sender.sendto(protocol.encode_imu(row), ("127.0.0.1", free_udp_port))
    time.sleep(0.3)
    process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=10) == 0
    assert "accepted 30  rejected 30 (foreign_source 30)" in process.stderr.read()
    data = read_session(tmp_path / "s.mcap")
    np.testing.assert_array_equal(data.fields, rows)
    assert data.metadata["paired"] == {"imu": source} and data.metadata["allow"] == [source]
    assert main(["inspect", str(tmp_path / "s.mcap")]) == 0
    assert f"paired       imu {source}" in capsys.readouterr().out
    watch.close()
    intruder.close()


def test_a_full_disk_stops_the_recorder_in_one_line_with_what_it_flushed(small_disk, free_udp_port):
    # A real 200 KB tmpfs (see the small_disk fixture): random samples fill it in a second or two.
    rows = sample_rows(20_000, seed=8)
    out = small_disk / "s.mcap"
    process = start_cli_recorder(out, free_udp_port)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        for i, row in enumerate(rows):
            if i % 50 == 0:
                if process.poll() is not None:
                    break
                time.sleep(0.02)
            sock.sendto(protocol.encode_imu(row), ("127.0.0.1", free_udp_port))
    assert process.wait(timeout=10) == 2
    lines = process.stderr.read().splitlines()
    assert len(lines) == 1 and "Traceback" not in lines[0], lines  # after the "recording to ..." line
    assert lines[0].startswith("watchdemo record: error: stopped recording after ")
    assert f"cannot write {out}: No space left on device" in lines[0]
    data = read_session(out)
    kept = len(data.fields)
    assert 0 < kept < i and not data.complete
    np.testing.assert_array_equal(data.fields, rows[:kept])  # what was flushed, intact
    assert main(["inspect", str(out)]) == 0


def test_duration_stops_the_recorder(tmp_path, free_udp_port):
    start = time.monotonic()
    assert main(["record", "--out", str(tmp_path / "s.mcap"), "--port", str(free_udp_port), "--duration", "0.5", "--quiet"]) == 0
    assert time.monotonic() - start < 5
    assert read_session(tmp_path / "s.mcap").complete


def test_port_in_use_is_one_clear_line(tmp_path, capsys):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        port = busy.getsockname()[1]
        status = main(["record", "--out", str(tmp_path / "s.mcap"), "--host", "127.0.0.1", "--port", str(port)])
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and "already in use" in err and str(port) in err
    assert not (tmp_path / "s.mcap").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--out", "{tmp}/missing-dir/s.mcap"], "does not exist"),
        (["--out", "{tmp}/exists.mcap"], "--overwrite"),
        (["--out", "{tmp}/a-file/s.mcap"], "does not exist"),
    ],
)
def test_bad_output_paths_are_one_clear_line(tmp_path, capsys, free_udp_port, args, message):
    (tmp_path / "exists.mcap").write_bytes(b"precious")
    (tmp_path / "a-file").write_text("not a directory")
    args = [a.format(tmp=tmp_path) for a in args]
    assert main(["record", *args, "--port", str(free_udp_port)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert (tmp_path / "exists.mcap").read_bytes() == b"precious"


def test_recorder_api_refuses_unwritable_path_and_frees_the_port(tmp_path, free_udp_port):
    with pytest.raises(UserError, match="cannot write"):
        Recorder(tmp_path / "no" / "s.mcap", host="127.0.0.1", port=free_udp_port)
    Recorder(tmp_path / "s.mcap", host="127.0.0.1", port=free_udp_port).close()  # port free again


@pytest.mark.parametrize(
    "args",
    [["--port", "http"], ["--port", "70000"], ["--duration", "-1"], ["--shoulder", "1,2"], ["--upper-arm", "3"],
     ["--allow", "127.0.0.1:70000"], ["--allow", "127.0.0.1,"], ["--allow", ":46000"]],
)
def test_bad_options_exit_non_zero_without_traceback(tmp_path, capsys, args):
    with pytest.raises(SystemExit) as exit_info:
        main(["record", "--out", str(tmp_path / "s.mcap"), *args])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "error: argument" in err and "Traceback" not in err
    assert not (tmp_path / "s.mcap").exists()


def test_record_cli_writes_subject_and_placement_metadata(tmp_path, free_udp_port):
    out = tmp_path / "s.mcap"
    args = ["record", "--out", str(out), "--port", str(free_udp_port), "--duration", "0.3", "--quiet",
            "--subject", "lee", "--upper-arm", "0.31", "--lower-arm", "0.27", "--handedness", "left",
            "--shoulder", "0.3,-0.1,0.5", "--facing", "90", "--scale", "1.1", "--offset", "0,0,0.05"]
    assert main(args) == 0
    data = read_session(out)
    assert (data.metadata["subject"], data.metadata["upper_arm_m"], data.metadata["lower_arm_m"]) == ("lee", 0.31, 0.27)
    assert data.metadata["handedness"] == "left"
    assert data.placement == Placement(shoulder=(0.3, -0.1, 0.5), facing_rad=math.pi / 2, scale=1.1, offset=(0, 0, 0.05))
    assert data.metadata["imu_port"] == free_udp_port and os.path.getsize(out) > 0


def make_status(elapsed_s: float, **changes) -> RecorderStatus:
    values = dict(elapsed_s=elapsed_s, rate_hz=84.2, accepted=1000, rejected={"size": 2, "dt": 0, "nonfinite": 1},
                  clock_backwards=0, audio_datagrams=0, calibrated=True)
    return RecorderStatus(**{**values, **changes})


def test_status_line_names_rate_counts_reasons_and_calibration():
    line = make_status(12.0).line()
    assert "84.2 Hz" in line and "accepted 1000" in line and "rejected 3 (size 2, nonfinite 1)" in line
    assert " calibrated" in line and "clock" not in line
    assert "not calibrated" in make_status(1.0, calibrated=False).line()
    assert "clock backwards 4" in make_status(1.0, clock_backwards=4).line()


def _read_all(controller: int) -> str:
    """Everything written to a pseudo-terminal whose other end is closed (a read may return part)."""
    chunks = []
    while True:
        try:
            chunk = os.read(controller, 10000)
        except OSError:  # EIO once the terminal side is closed and drained
            break
        if not chunk:
            break
        chunks.append(chunk)
    os.close(controller)
    return b"".join(chunks).decode()


def test_status_printer_updates_in_place_on_a_terminal_and_prints_lines_otherwise():
    plain = io.StringIO()
    printer = StatusPrinter(plain, every_s=5.0)
    for t in np.arange(0.5, 12.0, 0.5):
        printer(make_status(t))
    printer.finish()
    assert plain.getvalue().count("\n") == 3 and "\r" not in plain.getvalue()  # at 0.5, 5.5 and 10.5 s
    controller, terminal = os.openpty()
    with os.fdopen(terminal, "w") as tty:
        printer = StatusPrinter(tty)
        for t in (0.5, 1.0, 1.5):
            printer(make_status(t))
        printer.finish()
    written = _read_all(controller)
    assert written.count("\r") >= 3 and written.rstrip("\r\n").count("\n") == 0


def test_quiet_recorder_prints_only_its_first_and_last_line(tmp_path, free_udp_port):
    result = subprocess.run(
        [*WATCHDEMO, "record", "--out", str(tmp_path / "s.mcap"), "--port", str(free_udp_port), "--quiet",
         "--duration", "1.2"],
        capture_output=True, text=True, timeout=60,
    )
    assert result.returncode == 0
    lines = result.stderr.splitlines()
    assert len(lines) == 2 and "listening on" in lines[0] and lines[1].startswith("wrote ")


def load_experiment(name: str):
    """A script of ``experiments/`` as a module, to run a short version of it here."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, Path(__file__).parents[1] / "experiments" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def test_a_short_fuzz_keeps_every_valid_datagram_writes_no_invalid_one_and_counts_add_up(tmp_path):
    # experiments/fuzz_recorder.py at a few thousand datagrams (the experiment sends 10^6 + 10^5 per stream).
    fuzz = load_experiment("fuzz_recorder")
    result = fuzz.run_fuzz(tmp_path, batches=3, valid_per_batch=50, scale=0.5, bursts=1, burst_size=3000)
    assert result["checks"] == {name: True for name in result["checks"]}, result["checks"]
    imu, audio = result["streams"]["imu"], result["streams"]["audio"]
    assert imu["sent_mutated"] + audio["sent_mutated"] > 5000
    assert imu["by_kind"]["nonfinite"] == {"nonfinite": 3 * 75} and imu["by_kind"]["foreign"] == {"foreign_source": 3 * 40}
    assert imu["by_kind"]["bitflip"]["kept"] > 0 and audio["by_kind"]["bitflip"] == {"kept": 3 * 30}  # still valid: kept
    assert imu["kept"] == imu["valid_by_oracle"] > imu["sent_valid"]
