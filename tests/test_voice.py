"""Offline voice commands: real pocketsphinx on real espeak-ng speech, over real UDP into the real recorder."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import wave

import numpy as np
import pytest
from test_recorder import start_cli_recorder

from watchdemo.cli import main
from watchdemo.record import protocol
from watchdemo.record.voice import COMMANDS, PAD_S, Recognizer, datagram_samples, hear, to_16k
from watchdemo.sim.speech import Utterance, speech_track
from watchdemo.sim.virtual_session import make_session

WATCHDEMO = [sys.executable, "-m", "watchdemo.cli"]
RATE = protocol.AUDIO_SAMPLE_RATE_HZ

pytestmark = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed (scripts/setup.sh installs it)")


@pytest.fixture(scope="module")
def recognizer():
    return Recognizer()


def write_wav(path, samples, rate, channels=1, width=2):
    with wave.open(str(path), "wb") as wav:
        wav.setnchannels(channels)
        wav.setsampwidth(width)
        wav.setframerate(rate)
        wav.writeframes(np.asarray(samples).tobytes())


def test_each_command_is_heard_at_its_time(recognizer):
    said = [Utterance(0.8 + 2.0 * i, phrase, voice) for i, (phrase, voice) in enumerate(zip(COMMANDS, ("en-us+f3", "en-gb", "en-029", "en-us")))]
    track = speech_track(said, 9.0, snr_db=20, noise_kind="pink", seed=1)
    heard = hear(track, RATE, recognizer)
    assert [h.phrase for h in heard] == list(COMMANDS)
    for h, u in zip(heard, said):
        assert abs(h.start_s - u.t_s) <= PAD_S + 0.02  # the phrase can take in the padding (PAD_S)


def test_an_accent_is_heard_as_its_own_pronunciation_with_its_own_threshold():
    """Scottish "go back" decodes as the open-/a/ variant, American as the dictionary's, and each is
    held to its own threshold (one per phrase let the variant's false alarms silence American voices)."""
    from watchdemo.record.voice import VARIANTS

    said = [Utterance(0.8, "go back", "en-gb-scotland"), Utterance(3.0, "go back", "en-us+f3")]
    track = speech_track(said, 5.5, snr_db=20, noise_kind="pink", seed=1)
    lenient = dict.fromkeys(VARIANTS, -np.inf)
    heard = hear(track, RATE, Recognizer(thresholds=lenient))
    assert [(h.phrase, h.variant) for h in heard] == [("go back", "go back/scottish"), ("go back", "go back")]
    strict = Recognizer(thresholds={**lenient, "go back/scottish": np.inf})
    assert [h.variant for h in hear(track, RATE, strict)] == ["go back"]


def test_flite_voices_speak_at_their_pace_and_are_heard(recognizer):
    from watchdemo.sim.speech import BABBLE_TEXT, FLITE_VOICES, synthesize

    slow, fast = (len(synthesize(BABBLE_TEXT[0], "flite:rms", wpm)) for wpm in (130, 190))
    assert 1.4 < slow / fast < 1.52  # 190/130 = 1.46
    said = [Utterance(0.8 + 2.0 * i, phrase, voice) for i, (phrase, voice) in enumerate(zip(COMMANDS, FLITE_VOICES))]
    heard = hear(speech_track(said, 9.0, snr_db=20, noise_kind="pink", seed=5), RATE, recognizer)
    assert [h.phrase for h in heard] == list(COMMANDS)


def test_an_unknown_flite_voice_is_refused_in_one_line():
    from watchdemo.core.errors import UserError
    from watchdemo.sim.speech import synthesize

    with pytest.raises(UserError, match="flite has no voice 'nobody': use one of flite:slt, flite:rms"):
        synthesize("stop", "flite:nobody")


def test_markers_are_heard_in_white_noise_at_10_db(recognizer):
    from watchdemo.record.voice import FEATURES, MARKER_PHRASES

    said = [Utterance(0.8, MARKER_PHRASES["start"], "en-us"), Utterance(3.0, MARKER_PHRASES["stop"], "en-gb")]
    track = speech_track(said, 5.5, snr_db=10, noise_kind="white", seed=1)
    heard = hear(track, RATE, recognizer)
    assert [h.phrase for h in heard] == [u.text for u in said]
    assert all(len(h.features) == len(FEATURES) and h.margin >= recognizer.thresholds[h.variant] for h in heard)


def test_ordinary_speech_and_noise_give_no_command(recognizer):
    said = [Utterance(0.5, "I think the meeting was moved to thursday afternoon"), Utterance(4.5, "thank you", "en-gb")]
    track = speech_track(said, 7.0, snr_db=10, noise_kind="babble", seed=2)
    assert hear(track, RATE, recognizer) == []


def test_garbled_or_missing_audio_never_gives_a_command(recognizer):
    rng = np.random.default_rng(0)
    random_bytes = [rng.bytes(protocol.AUDIO_DATAGRAM_SIZE) for _ in range(400)]  # full-scale noise, 9 s
    spoken = protocol.encode_audio(speech_track([Utterance(0.5, "follow me")], 2.0, seed=3))
    datagrams = [spoken[i : i + protocol.AUDIO_DATAGRAM_SIZE] for i in range(0, len(spoken), protocol.AUDIO_DATAGRAM_SIZE)]
    truncated = [d[: rng.integers(1, len(d))] for d in datagrams]
    assert len(datagram_samples(random_bytes)) == 400 * 1024
    assert hear(datagram_samples(random_bytes), RATE, recognizer) == []
    assert len(datagram_samples(truncated)) == 0 and hear(datagram_samples(truncated), RATE, recognizer) == []
    assert hear(np.zeros(5 * RATE, np.int16), RATE, recognizer) == []
    assert hear(np.zeros(0, np.int16), RATE, recognizer) == []
    # The same speech whole is heard, so it is the damage that silences it.
    assert [h.phrase for h in hear(datagram_samples(datagrams), RATE, recognizer)] == ["follow me"]


def test_the_microphone_stream_in_datagrams_equals_one_pass_over_the_recording():
    """What live decodes (datagram by datagram) is what `watchdemo voice` decodes, sample for sample."""
    import soxr

    from watchdemo.record.microphone import MicrophoneStream, denoise

    samples = speech_track([Utterance(1.0, "stop"), Utterance(2.5, "go back")], 4.0, snr_db=5, noise_kind="pink", seed=6)
    heard = to_16k(samples, RATE)
    assert len(heard) == 4 * 16000
    np.testing.assert_array_equal(heard, np.clip(np.round(soxr.resample(samples.astype(np.float32), RATE, 16000)), -32768, 32767))
    stream = MicrophoneStream(RATE)
    parts = [stream.push(samples[start : start + 1024]) for start in range(0, len(samples), 1024)]
    parts.append(stream.push(np.zeros(0, np.int16), last=True))
    np.testing.assert_array_equal(np.concatenate([p[0] for p in parts]), heard)
    cleaned, speech = denoise(heard)
    np.testing.assert_array_equal(np.concatenate([p[1] for p in parts]), cleaned)
    np.testing.assert_array_equal(np.concatenate([p[2] for p in parts]), speech)
    assert len(speech) == 4 * 100  # one per 10 ms frame


def test_denoised_speech_lines_up_with_the_speech_heard():
    from watchdemo.record.microphone import denoise
    from watchdemo.sim.speech import synthesize

    heard = to_16k(speech_track([Utterance(1.0, "open gripper")], 3.0, snr_db=20, noise_kind="white", seed=3), RATE)
    cleaned = denoise(heard)[0].astype(float)
    lags = range(-200, 201)
    match = [np.dot(cleaned[200 + lag : len(cleaned) - 200 + lag], heard[200:-200].astype(float)) for lag in lags]
    assert abs(lags[int(np.argmax(match))]) <= 2  # RNNoise's two frames of delay are taken out
    speech = denoise(heard)[1]
    spoken = len(synthesize("open gripper")) * 100 // RATE
    assert speech[100 : 100 + spoken].mean() > 0.7 and speech[100 + spoken + 30 :].mean() < 0.2  # so are its frames


def test_denoising_takes_out_steady_noise_and_keeps_the_speech():
    from watchdemo.record.microphone import denoise
    from watchdemo.sim.speech import synthesize

    said = [Utterance(2.0, "open gripper")]
    track = to_16k(speech_track(said, 8.0, snr_db=5, noise_kind="white", seed=7), RATE)
    speech = to_16k(speech_track(said, 8.0, snr_db=200, seed=7), RATE).astype(float)
    cleaned = denoise(track)[0].astype(float)
    spoken = slice(2 * 16000, int((2.0 + len(synthesize("open gripper")) / RATE) * 16000))
    quiet = slice(4 * 16000, 7 * 16000)

    def db(x):
        return 10 * np.log10(np.mean(np.square(x)))

    # RNNoise takes the noise between words out almost entirely, and keeps the words: at 5 dB SNR
    # the words come out nearer the speech alone than the noisy track was.
    assert db(cleaned[quiet]) < db(track[quiet].astype(float)) - 20
    assert abs(db(cleaned[spoken]) - db(speech[spoken])) < 1.5
    assert db(cleaned[spoken] - speech[spoken]) < db(track[spoken] - speech[spoken]) - 1


def test_where_denoising_muted_the_speaker_in_babble_the_audio_is_decoded_as_heard(recognizer):
    from watchdemo.record.microphone import denoise
    from watchdemo.record.voice import MAX_SUPPRESSION_DB, _level_db
    from watchdemo.sim.speech import synthesize

    said = [Utterance(1.0, "go back", "en-us"), Utterance(3.5, "follow me", "flite:slt")]
    track = to_16k(speech_track(said, 6.0, snr_db=20, noise_kind="babble", seed=2), RATE)
    spoken = slice(16000, 16000 + len(synthesize("go back")) * 16000 // RATE)
    cleaned, speech = denoise(track)
    assert _level_db(cleaned[spoken]) < _level_db(track[spoken]) - MAX_SUPPRESSION_DB  # RNNoise muted it
    assert speech[100:100 + len(synthesize("go back")) * 100 // RATE].mean() > 0.5  # though it heard speech
    assert [h.phrase for h in recognizer.recognize(track)] == ["go back", "follow me"]


def test_voice_cli_reads_a_wav_of_another_rate(tmp_path, capsys):
    from scipy.signal import resample_poly

    track = speech_track([Utterance(1.0, "open gripper", "en-gb"), Utterance(3.5, "go back")], 5.0, snr_db=20, seed=4)
    path = tmp_path / "mic.wav"
    write_wav(path, np.round(resample_poly(track.astype(float), 441, 880)).astype(np.int16), 22050)
    assert main(["voice", str(path), "--json"]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert [c["command"] for c in result["commands"]] == ["open gripper", "go back"]
    assert np.allclose([c["t"] for c in result["commands"]], [1.0, 3.5], atol=0.5)
    assert result["seconds"] == pytest.approx(5.0, abs=0.01)


@pytest.mark.parametrize("channels,width", [(2, 2), (1, 1)])
def test_voice_cli_refuses_stereo_or_other_sample_widths_in_one_line(tmp_path, capsys, channels, width):
    path = tmp_path / "bad.wav"
    write_wav(path, np.zeros(1600 * channels * width, np.uint8), 16000, channels, width)
    assert main(["voice", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "mono 16-bit" in err


def test_voice_cli_says_a_session_has_no_audio(tmp_path, capsys):
    path = make_session(task="random", seconds=2, seed=1).write_recording(tmp_path / "s.mcap")
    assert main(["voice", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no audio" in err


def test_virtual_watch_says_two_commands_into_the_recorder(tmp_path, free_udp_port):
    """watchdemo watch --say -> UDP loopback -> watchdemo record --audio -> watchdemo voice --json."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        audio_port = probe.getsockname()[1]
    out = tmp_path / "s.mcap"
    recorder = start_cli_recorder(out, free_udp_port, "--audio-port", str(audio_port))
    watch = subprocess.run(
        [*WATCHDEMO, "watch", "--to", f"127.0.0.1:{free_udp_port}", "--audio-port", str(audio_port), "--seconds", "5",
         "--say", "1.0:open gripper,3.0:follow me", "--voice", "en-gb", "--snr", "15", "--quiet"],
        capture_output=True, text=True, timeout=60,
    )
    assert watch.returncode == 0, watch.stderr
    recorder.terminate()
    assert recorder.wait(timeout=10) == 0
    voice = subprocess.run([*WATCHDEMO, "voice", str(out), "--json"], capture_output=True, text=True, timeout=60)
    assert voice.returncode == 0, voice.stderr
    result = json.loads(voice.stdout.strip().splitlines()[-1])
    assert [c["command"] for c in result["commands"]] == ["open gripper", "follow me"]
    assert np.allclose([c["t"] for c in result["commands"]], [1.0, 3.0], atol=0.5)
    streamed_s = make_session(task="random", seconds=5, seed=0).send_time_s[-1]  # what watch --seconds 5 streamed
    assert result["seconds"] == pytest.approx(streamed_s, abs=0.3)


@pytest.fixture(scope="module")
def marked_by_voice(tmp_path_factory):
    """A two-placement shelf session whose person says the markers, streamed over UDP into the recorder."""
    from test_recorder import RecorderThread

    from watchdemo.record.session_io import read_session
    from watchdemo.sim.speech import marker_utterances
    from watchdemo.sim.virtual_watch import stream_session

    from watchdemo.envs.goals import goal_set

    session = make_session(task="shelf", goals_world=goal_set("demo")[:2], seed=4)
    said = marker_utterances(session.events, "en-gb")
    track = speech_track(said, float(session.send_time_s[-1]), snr_db=20, seed=5)
    path = tmp_path_factory.mktemp("voice") / "s.mcap"
    rec = RecorderThread(path, audio=True, **session.recording_metadata())
    stream_session(session, rec.recorder.imu_address, speed=2, audio_to=rec.recorder.audio_address, audio=track)
    rec.stop()
    return session, read_session(path)


def test_spoken_markers_become_events_where_the_demos_begin_and_end(marked_by_voice, recognizer):
    from watchdemo.record.voice import voice_events

    session, recorded = marked_by_voice
    events = voice_events(recorded, recognizer)
    assert [e["kind"] for e in events] == [e["kind"] for e in session.events] == ["start", "stop"] * 2
    stream_start_ns = recorded.receive_time_ns[0] - session.send_time_s[0] / 2 * 1e9
    spoken_s = [(e["t_ns"] - stream_start_ns) / 1e9 * 2 for e in events]  # back to the person's time (speed 2)
    assert np.allclose(spoken_s, [e["t"] for e in session.events], atol=0.3)


def test_demos_build_takes_the_markers_from_voice_and_says_so(marked_by_voice, tmp_path):
    from watchdemo.demos.dataset import build_demos

    _, recorded = marked_by_voice
    demo_set = build_demos([recorded.path], None, mc_samples=0, plot=False)
    assert len(demo_set.demos) == 2 and all(d["segment_source"] == "events" for d in demo_set.demos)
    assert any("markers came from voice (heard 2 'begin recording', 2 'finish recording', 0 'delete recording')" in n for n in demo_set.manifest["notes"])


def test_watch_say_needs_seconds_and_a_phrase(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["watch", "--say", "stop"])
    assert exit_.value.code == 2 and "is not SECONDS:PHRASE" in capsys.readouterr().err


def test_a_phrase_past_the_session_end_is_refused(capsys):
    assert main(["watch", "--seconds", "2", "--say", "30:open gripper", "--quiet"]) == 2
    assert "does not fit in the" in capsys.readouterr().err


@pytest.mark.parametrize(
    "kinds, trusted",
    [
        (["start", "stop", "start", "discard"], True),
        (["start", "stop", "start"], False),  # the last 'finish recording' was missed
        (["start", "start", "stop"], False),  # an 'finish recording' in between was missed
        (["stop", "start", "stop"], False),  # a 'begin recording' was missed
        ([], False),
    ],
)
def test_spoken_markers_are_trusted_only_when_none_was_missed(kinds, trusted):
    from watchdemo.demos.dataset import _paired

    assert _paired([{"kind": kind} for kind in kinds]) is trusted
