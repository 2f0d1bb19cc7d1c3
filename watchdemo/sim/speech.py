"""The virtual person's voice: phrases spoken by ``espeak-ng`` or ``flite``, mixed with noise into a microphone track.

What the watch's microphone would pick up while someone gives the robot spoken commands: each
phrase is synthesised once per (text, voice, speed) and process (an in-memory cache; nothing is
written to disk), resampled to the app's 44,000 Hz, placed at the time the scenario says, and mixed
with noise (white, pink, or babble made from other synthetic speech) at a chosen signal-to-noise
ratio. Between and around the phrases there is only the noise, as between a real person's words.

The SNR is measured as the recogniser hears it: speech and noise powers after resampling to 16 kHz
(:data:`BAND_RATE_HZ`), so noise above 8 kHz, which a recogniser never sees, does not flatter the
figure. Speech power is that of its active part (frames within 30 dB of its loudest), as in ITU-T
P.56, so pauses inside a phrase do not lower it.
"""

from __future__ import annotations

import dataclasses
import functools
import io
import os
import shutil
import subprocess
import tempfile
import wave
from typing import Sequence

import numpy as np
from scipy.signal import resample_poly

from watchdemo.core.errors import UserError
from watchdemo.record.protocol import AUDIO_SAMPLE_RATE_HZ

#: The recogniser's sample rate: SNRs are measured in its band.
BAND_RATE_HZ = 16_000
#: RMS of active speech in the track, as a fraction of full scale (-26 dBFS: a voice at arm's length).
SPEECH_RMS = 0.05
#: Noise kinds :func:`noise` makes.
NOISE_KINDS = ("white", "pink", "babble")
#: English espeak-ng voices, with variants for female and other timbres: formant synthesis, the
#: least like a person.
ESPEAK_VOICES = (
    "en-us", "en-gb", "en-gb-scotland", "en-029", "en-gb-x-rp", "en-us-nyc", "en-gb-x-gbclan",
    "en-gb-x-gbcwmd", "en-us+f3", "en-gb+f2", "en-us+m3", "en-029+f4",
)
#: flite's English voices (CMU, Debian's ``flite``), named ``flite:<voice>``: four recorded speakers,
#: American female and male (slt, rms, kal16, a diphone voice) and Scottish male (awb), synthesised
#: from their recordings, so nearer real speech than espeak-ng's formants.
FLITE_VOICES = ("flite:slt", "flite:rms", "flite:awb", "flite:kal16")
#: Every voice :func:`synthesize` speaks.
VOICES = ESPEAK_VOICES + FLITE_VOICES
#: flite's own pace (duration stretch 1) in espeak-ng's words per minute: its voices read the babble
#: sentences as fast as espeak-ng's ``en-us`` does at 145 (rms) to 185 (kal16) wpm, 163 on average.
FLITE_WPM = 165
#: What the babble talkers read (ordinary speech with no command words in it).
BABBLE_TEXT = (
    "I left my umbrella on the bus this morning and had to walk home in the rain.",
    "The museum opens at nine and the queue is usually short on weekdays.",
    "Her sister moved to the coast last summer and loves the quiet there.",
    "We ran out of milk, so someone needs to pick some up on the way home.",
    "The quarterly report shows that sales in the north rose by eleven percent.",
    "He plays the piano every evening after dinner, mostly old jazz tunes.",
)
#: Talkers summed into babble noise: few enough that single words stay audible, as in a canteen.
BABBLE_TALKERS = 6
#: A marker phrase ends this long before a demo starts, or starts this long after it ends, seconds.
MARKER_LEAD_S = 0.15
#: Frames for the active-speech level, seconds.
_LEVEL_FRAME_S = 0.02
#: Frames quieter than this below the loudest are pauses, not speech (P.56's margin, roughly).
_ACTIVE_RANGE_DB = 30.0
#: Leading and trailing samples quieter than this (of full scale) are espeak's padding, trimmed.
_TRIM_LEVEL = 0.003
#: Lowest frequency of pink noise, Hz (below it the spectrum is flat, so the track has no drift).
_PINK_FLOOR_HZ = 20.0


@dataclasses.dataclass(frozen=True)
class Utterance:
    """One phrase the virtual person says.

    Attributes:
        t_s: when the phrase starts (its first sound), seconds from the start of the track.
        text: what is said.
        voice: an espeak-ng voice, e.g. ``en-gb`` or ``en-us+f3``, or a flite one, e.g. ``flite:slt``
            (see :data:`VOICES`).
        speed_wpm: speaking rate, words per minute (espeak-ng's default is 175; flite's own pace is :data:`FLITE_WPM`).
    """

    t_s: float
    text: str
    voice: str = "en-us"
    speed_wpm: int = 160


def require(program: str) -> str:
    """The path of ``program`` (espeak-ng or flite); :class:`UserError` if it is not installed."""
    path = shutil.which(program)
    if path is None:
        raise UserError(f"{program} is not installed (apt-get install {program}; scripts/setup.sh installs it)")
    return path


@functools.lru_cache(maxsize=1024)
def synthesize(text: str, voice: str = "en-us", speed_wpm: int = 160) -> np.ndarray:
    """``text`` spoken in ``voice``: float32 at 44,000 Hz, active-speech RMS 1, silence trimmed.

    Cached per process (the array is read-only), so a benchmark's thousand utterances of a few
    phrases run the synthesiser once per phrase, voice and speed.
    """
    if voice.startswith("flite:"):
        wav = _flite(text, voice.removeprefix("flite:"), speed_wpm)
    else:
        wav = _espeak(text, voice, speed_wpm)
    with wave.open(io.BytesIO(wav)) as reader:
        rate = reader.getframerate()
        raw = np.frombuffer(reader.readframes(reader.getnframes()), dtype="<i2")
    gcd = np.gcd(AUDIO_SAMPLE_RATE_HZ, rate)
    samples = resample_poly(raw.astype(np.float64) / 32768.0, AUDIO_SAMPLE_RATE_HZ // gcd, rate // gcd)
    loud = np.flatnonzero(np.abs(samples) > _TRIM_LEVEL)
    if len(loud) == 0:
        raise UserError(f"voice {voice!r} said nothing for {text!r}")
    samples = samples[loud[0] : loud[-1] + 1]
    speech = (samples / active_rms(samples)).astype(np.float32)
    speech.setflags(write=False)
    return speech


def _espeak(text: str, voice: str, speed_wpm: int) -> bytes:
    """espeak-ng's WAV of ``text``."""
    result = subprocess.run(
        [require("espeak-ng"), "--stdout", "-v", voice, "-s", str(int(speed_wpm)), "--", text],
        capture_output=True,
        check=False,
    )
    if result.returncode != 0 or not result.stdout:
        message = result.stderr.decode(errors="replace").strip().splitlines()
        raise UserError(f"espeak-ng cannot say {text!r} in voice {voice!r}: {message[0] if message else 'no audio'}")
    return result.stdout


def _flite(text: str, voice: str, speed_wpm: int) -> bytes:
    """flite's WAV of ``text`` (flite writes only to a file, and speaks an unknown voice as its default)."""
    if f"flite:{voice}" not in FLITE_VOICES:
        raise UserError(f"flite has no voice {voice!r}: use one of {', '.join(FLITE_VOICES)}")
    with tempfile.TemporaryDirectory(prefix="watchdemo-flite-") as folder:
        path = os.path.join(folder, "speech.wav")
        result = subprocess.run(
            [require("flite"), "-voice", voice, "--setf", f"duration_stretch={FLITE_WPM / speed_wpm:.4f}",
             "-t", text, "-o", path],
            capture_output=True,
            check=False,
        )
        if result.returncode != 0 or not os.path.exists(path):
            message = (result.stderr or result.stdout).decode(errors="replace").strip().splitlines()
            raise UserError(f"flite cannot say {text!r} in voice {voice!r}: {message[0] if message else 'no audio'}")
        with open(path, "rb") as wav:
            return wav.read()


def active_rms(samples: np.ndarray, rate_hz: int = AUDIO_SAMPLE_RATE_HZ) -> float:
    """RMS over the active frames of speech: those within 30 dB of the loudest frame."""
    width = max(int(rate_hz * _LEVEL_FRAME_S), 1)
    n = len(samples) // width * width
    frames = np.asarray(samples[:n], dtype=np.float64).reshape(-1, width) if n else np.asarray(samples, float)[None]
    power = np.mean(frames**2, axis=1)
    active = power >= power.max() * 10 ** (-_ACTIVE_RANGE_DB / 10)
    return float(np.sqrt(np.mean(power[active]))) or 1.0


def band_rms(samples: np.ndarray) -> float:
    """RMS of a 44 kHz signal as the recogniser hears it, after resampling to 16 kHz."""
    heard = resample_poly(np.asarray(samples, dtype=np.float64), 4, 11)
    return float(np.sqrt(np.mean(heard**2)))


def noise(kind: str, n_samples: int, rng: np.random.Generator) -> np.ndarray:
    """``n_samples`` of noise at 44 kHz, RMS 1 in the recogniser's band (:func:`band_rms`).

    ``white``: flat; ``pink``: 3 dB less per octave, like room and handling noise; ``babble``:
    :data:`BABBLE_TALKERS` voices (espeak-ng and flite) reading :data:`BABBLE_TEXT` at once, the hardest kind,
    because it is speech itself.
    """
    if kind == "white":
        signal = rng.standard_normal(n_samples)
    elif kind == "pink":
        spectrum = np.fft.rfft(rng.standard_normal(n_samples))
        frequency = np.fft.rfftfreq(n_samples, 1.0 / AUDIO_SAMPLE_RATE_HZ)
        signal = np.fft.irfft(spectrum / np.sqrt(np.maximum(frequency, _PINK_FLOOR_HZ)), n_samples)
    elif kind == "babble":
        signal = sum(_talker(n_samples, rng) for _ in range(BABBLE_TALKERS))
    else:
        raise UserError(f"unknown noise {kind!r}: use one of {', '.join(NOISE_KINDS)}")
    return (signal / (band_rms(signal) or 1.0)).astype(np.float32)


def speech_track(
    utterances: Sequence[Utterance],
    seconds: float,
    *,
    snr_db: float = 20.0,
    noise_kind: str = "pink",
    seed: int = 0,
) -> np.ndarray:
    """The microphone track: the utterances at their times over noise, int16 at 44,000 Hz.

    Args:
        utterances: what is said and when; each must end within ``seconds``.
        seconds: length of the track.
        snr_db: active speech to noise power, in the recogniser's band (module docstring).
        noise_kind: one of :data:`NOISE_KINDS`.
        seed: seeds the noise.

    Raises:
        UserError: a phrase starts before 0 or ends after ``seconds``, or espeak-ng is missing.
    """
    n = int(round(seconds * AUDIO_SAMPLE_RATE_HZ))
    speech = np.zeros(n, dtype=np.float64)
    for utterance in utterances:
        spoken = synthesize(utterance.text, utterance.voice, utterance.speed_wpm)
        start = int(round(utterance.t_s * AUDIO_SAMPLE_RATE_HZ))
        if start < 0 or start + len(spoken) > n:
            raise UserError(
                f"{utterance.text!r} at {utterance.t_s:.2f} s does not fit in the {seconds:.2f} s of audio"
            )
        speech[start : start + len(spoken)] += spoken
    # Phrases are normalised so that their active RMS is 1; the noise's band RMS is 1 too.
    level = SPEECH_RMS * speech + SPEECH_RMS / 10 ** (snr_db / 20) * noise(noise_kind, n, np.random.default_rng(seed))
    return np.clip(np.round(level * 32767), -32768, 32767).astype(np.int16)


def _talker(n_samples: int, rng: np.random.Generator) -> np.ndarray:
    """One babble talker: babble sentences in a random voice, back to back, from a random point."""
    voice = VOICES[rng.integers(len(VOICES))]
    speed = int(rng.integers(140, 200))
    sentences = [synthesize(text, voice, speed) for text in rng.permutation(BABBLE_TEXT)]
    pause = np.zeros(int(0.3 * AUDIO_SAMPLE_RATE_HZ), dtype=np.float32)
    cycle = np.concatenate([part for sentence in sentences for part in (sentence, pause)])
    offset = int(rng.integers(len(cycle)))
    repeats = -(-(n_samples + offset) // len(cycle))
    return np.tile(cycle, repeats)[offset : offset + n_samples]


def marker_utterances(events: Sequence[dict], voice: str = "en-us", speed_wpm: int = 160) -> list[Utterance]:
    """What a person marking their demos says: the marker phrase of each ``start``/``stop`` event.

    ``begin recording`` ends :data:`MARKER_LEAD_S` before the demo's first movement (people speak, then
    move), ``finish recording`` starts :data:`MARKER_LEAD_S` after its placing hold ends, so the recogniser's
    events (:func:`watchdemo.record.voice.voice_events`) fall where the session's true markers are.
    """
    from watchdemo.record.voice import MARKER_PHRASES

    said = []
    for event in events:
        phrase = MARKER_PHRASES[event["kind"]]
        if event["kind"] == "start":
            t = event["t"] - MARKER_LEAD_S - len(synthesize(phrase, voice, speed_wpm)) / AUDIO_SAMPLE_RATE_HZ
        else:
            t = event["t"] + MARKER_LEAD_S
        said.append(Utterance(max(t, 0.0), phrase, voice, speed_wpm))
    return said
