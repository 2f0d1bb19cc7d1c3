"""Offline voice commands in the watch's microphone stream: pocketsphinx, restricted to a few phrases.

The paper's four robot commands (:data:`COMMANDS`) and three recording markers (:data:`MARKERS`),
found in 16-bit PCM of any rate (the watch sends 44,000 Hz) in four steps, chosen on synthetic
speech (``watchdemo.sim.speech``) and measured as a whole by ``experiments/voice_commands.py``:

1. Resample to pocketsphinx's 16 kHz (``scipy.signal.resample_poly``, in blocks).
2. Cut the audio into utterances by energy (:func:`utterances`): 10 ms frames whose 250-4000 Hz
   energy is :data:`RISE_DB` above the running median of the last and next 1.5 s. The median
   follows steady noise and babble alike, where a fixed or low-percentile floor lets babble merge
   everything into one long piece. Commands are said on their own, so pieces longer than
   :data:`MAX_UTTERANCE_S` are ordinary speech and are not decoded.
3. Decode each utterance, with :data:`PAD_S` either side, three times: against a grammar of the
   phrases only (which phrase fits best, and where), and against two garbage models, what else it
   could have been: pocketsphinx's general English language model, and any sequence of phones.
4. The phrase is heard when its grammar score beats the better garbage model's by its threshold
   (:data:`THRESHOLDS`, per frame). Measured while developing, on the tuning voices: against the
   phone loop alone, right commands' median margin was 1.4 and false ones' -7.7, but a tenth of the
   right ones scored below -6.9 and a tenth of the false ones above -1.9; against the general model
   alone (its decodes of synthetic speech are poor) keeping 72% of right commands let through 117
   false ones per 10 minutes.

Held out (``experiments/results/voice_commands.json``): 42% of commands heard, 7.8 false commands per
10 minutes; keyphrase spotting (pocketsphinx's ``kws`` search) hears 8% with as many false ones, and
the grammar with nothing rejected, the ceiling of any threshold, 79%. The targets (97%, 1 per 10
minutes) are not met: pocketsphinx's acoustic model fits espeak-ng's synthetic voices poorly.
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Any, Iterable, Sequence

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d, percentile_filter, uniform_filter1d
from scipy.signal import resample_poly

from watchdemo.record import protocol

#: The paper's robot commands.
COMMANDS = ("stop", "follow me", "open gripper", "go back")
#: Recording markers, by the ``/demo/events`` kind each stands for. Two words each, so that none is as
#: short as "stop" or as common as "start" or "done" alone (one-word markers were not measured).
MARKERS = {"start demo": "start", "end demo": "stop", "discard demo": "discard"}
#: The marker phrase of each event kind.
MARKER_PHRASES = {kind: phrase for phrase, kind in MARKERS.items()}
#: Every phrase the recogniser listens for.
PHRASES = COMMANDS + tuple(MARKERS)
#: Pronunciations beyond the dictionary's: British "stop" (the dictionary has only American AA).
EXTRA_PRONUNCIATIONS = {"stop": ("S T AO P",)}
#: pocketsphinx's sample rate.
RATE_HZ = 16_000

#: Energy frames, seconds (pocketsphinx's own frame rate).
FRAME_S = 0.01
#: Energy is smoothed over this many frames before the threshold.
SMOOTH_FRAMES = 5
#: The running median's window, frames: long enough that a command is under half of it.
FLOOR_FRAMES = 300
#: Frames this far above the running median are speech. Measured while developing, on the tuning
#: voices: 3 dB keeps 96-100% of commands in one piece at 5 dB SNR, white, pink and babble alike;
#: 6 dB loses a fifth of them at 5 dB.
RISE_DB = 3.0
#: Speech pieces closer than this are one utterance (the closure in "stop", the gap in "start demo").
BRIDGE_S = 0.3
#: Shorter pieces are clicks, not words.
MIN_UTTERANCE_S = 0.15
#: Longer pieces are sentences, not commands (the longest phrase, "discard demo" at 130 wpm in the
#: slowest espeak-ng voice, lasts 1.3 s).
MAX_UTTERANCE_S = 2.5
#: Audio decoded either side of an utterance: weak consonants at its ends fall below the threshold.
PAD_S = 0.3
#: Beam widths of the grammar search: with the defaults (1e-48) the right phrase is pruned for voices
#: far from the acoustic model's (measured while developing: British "stop" came out as "open").
GRAMMAR_BEAMS = {"beam": 1e-80, "wbeam": 1e-60, "pbeam": 1e-80}
#: Minimum score margin per frame over the better garbage model, per phrase (log base 1.0001,
#: pocketsphinx's units): experiments/voice_commands.py's operating point where a false command
#: costs five missed ones, tuned on its six tuning voices. On its six held-out voices that hears
#: 42% of commands (68% at 20 dB SNR, 19% at 5 dB) with 7.8 false commands per 10 minutes of other
#: speech and noise, far from the 97% and 1 per 10 minutes wanted: the closed-set ceiling is only
#: 79% (98% at 20 dB), and no threshold on these margins separates commands from other speech well.
THRESHOLDS = {
    "stop": -1.1, "follow me": 0.59, "open gripper": 4.52, "go back": -1.55,
    "start demo": -1.32, "end demo": 2.69, "discard demo": 0.25,
}

_LOG_BASE = math.log(1.0001)
_RESAMPLE_BLOCK = 11 * 4096  # input samples per resampling block at 44 kHz
_RESAMPLE_CONTEXT = 11 * 64  # context either side of a block: more than the filter's half length


@dataclasses.dataclass(frozen=True)
class Heard:
    """A phrase the recogniser heard.

    Attributes:
        phrase: one of :data:`PHRASES`.
        start_s, end_s: where it was said, seconds from the start of the audio given.
        margin: its score over the better garbage model, per frame (at least its threshold).
    """

    phrase: str
    start_s: float
    end_s: float
    margin: float


def to_16k(samples: np.ndarray, rate_hz: int) -> np.ndarray:
    """Int16 PCM at ``rate_hz`` resampled to 16 kHz, in blocks (a session's hour fits in memory).

    Each block is filtered with context on both sides, so the result equals one whole resampling.
    """
    samples = np.asarray(samples, dtype=np.int16)
    if rate_hz == RATE_HZ:
        return samples.copy()
    gcd = math.gcd(RATE_HZ, int(rate_hz))
    up, down = RATE_HZ // gcd, int(rate_hz) // gcd
    block = max(_RESAMPLE_BLOCK // down, 1) * down
    context = max(_RESAMPLE_CONTEXT // down, 1) * down
    out = []
    for start in range(0, len(samples), block):
        lo = max(start - context, 0)
        piece = resample_poly(samples[lo : start + block + context].astype(np.float64), up, down)
        first = (start - lo) * up // down
        end = min(start + block, len(samples))
        out.append(piece[first : first + -(-end * up // down) - start * up // down])  # as many as one pass gives
    joined = np.concatenate(out) if out else np.zeros(0)
    return np.clip(np.round(joined), -32768, 32767).astype(np.int16)


def utterances(samples_16k: np.ndarray) -> list[tuple[float, float]]:
    """The pieces of speech short enough to be commands, as (start, end) seconds (see step 2)."""
    width = int(RATE_HZ * FRAME_S)
    n = len(samples_16k) // width
    if n == 0:
        return []
    frames = np.asarray(samples_16k[: n * width], dtype=np.float64).reshape(n, width)
    spectrum = np.abs(np.fft.rfft(frames * np.hanning(width), axis=1)) ** 2
    frequency = np.fft.rfftfreq(width, 1.0 / RATE_HZ)
    band = (frequency >= 250.0) & (frequency <= 4000.0)
    energy = uniform_filter1d(10.0 * np.log10(spectrum[:, band].sum(axis=1) + 1e-3), SMOOTH_FRAMES)
    on = energy > percentile_filter(energy, 50, size=FLOOR_FRAMES, mode="nearest") + RISE_DB
    bridge = int(round(BRIDGE_S / FRAME_S)) + 1
    on = minimum_filter1d(maximum_filter1d(on.astype(np.uint8), bridge), bridge).astype(bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(np.int8), [0]])))
    pieces = [(a * FRAME_S, b * FRAME_S) for a, b in zip(edges[::2], edges[1::2])]
    return [(a, b) for a, b in pieces if MIN_UTTERANCE_S <= b - a <= MAX_UTTERANCE_S]


class Recognizer:
    """pocketsphinx with the phrase grammar and two garbage models (see the module docstring).

    Args:
        phrases: the phrases to listen for (default :data:`PHRASES`); words must be in the dictionary.
        thresholds: minimum margin per phrase (default :data:`THRESHOLDS`).
    """

    def __init__(self, phrases: Sequence[str] = PHRASES, thresholds: dict[str, float] | None = None):
        from pocketsphinx import Decoder, get_model_path

        model = get_model_path()
        common = {
            "hmm": os.path.join(model, "en-us", "en-us"),
            "dict": os.path.join(model, "en-us", "cmudict-en-us.dict"),
            "loglevel": "FATAL",
            "bestpath": False,
        }
        self.thresholds = {**THRESHOLDS, **(thresholds or {})}
        self._grammar = Decoder(**common, **GRAMMAR_BEAMS)
        self._general = Decoder(**common, lm=os.path.join(model, "en-us", "en-us.lm.bin"))
        self._tokens: dict[str, str] = {}
        for phrase in phrases:
            words = [self._grammar.lookup_word(word) for word in phrase.split()]
            if None in words:
                raise ValueError(f"{phrase!r}: not every word is in pocketsphinx's dictionary")
            for number, pronunciation in enumerate((" ".join(words), *EXTRA_PRONUNCIATIONS.get(phrase, ()))):
                token = f"cmd_{phrase.replace(' ', '_')}_{number}"
                self._grammar.add_word(token, pronunciation, True)
                self._tokens[token] = phrase
        grammar = f"#JSGF V1.0;\ngrammar commands;\npublic <command> = {' | '.join(self._tokens)};\n"
        self._grammar.add_jsgf_string("commands", grammar)
        self._grammar.add_allphone_file("phones", os.path.join(model, "en-us", "en-us-phone.lm.bin"))

    def recognize(self, samples_16k: np.ndarray) -> list[Heard]:
        """The phrases heard in 16 kHz int16 audio, in time order."""
        samples_16k = np.asarray(samples_16k, dtype=np.int16)
        heard = []
        for start_s, end_s in utterances(samples_16k):
            lo = max(int((start_s - PAD_S) * RATE_HZ), 0)
            found = self.decode(samples_16k[lo : int((end_s + PAD_S) * RATE_HZ)])
            if found is not None and found.margin >= self.thresholds[found.phrase]:
                offset = lo / RATE_HZ
                heard.append(dataclasses.replace(found, start_s=found.start_s + offset, end_s=found.end_s + offset))
        return heard

    def decode(self, piece: np.ndarray) -> Heard | None:
        """The best phrase for one utterance and its margin over the garbage models, whatever its size."""
        self._grammar.activate_search("commands")
        grammar = _decode(self._grammar, piece)
        if grammar is None:
            return None
        score, frames, segments = grammar
        words = [s for s in segments if s.word in self._tokens]
        if not words:
            return None
        self._grammar.activate_search("phones")
        # A garbage model without a full path (the general one, on very short pieces) has nothing to beat.
        garbage = [g[0] for g in (_decode(self._grammar, piece), _decode(self._general, piece)) if g is not None]
        margin = (score - max(garbage)) / max(frames, 1) if garbage else math.inf
        first, last = words[0], words[-1]
        return Heard(self._tokens[first.word], first.start_frame * FRAME_S, (last.end_frame + 1) * FRAME_S, margin)


def hear(samples: np.ndarray, rate_hz: int, recognizer: Recognizer | None = None) -> list[Heard]:
    """The phrases heard in mono int16 PCM at ``rate_hz``, times in seconds from its start."""
    return (recognizer or Recognizer()).recognize(to_16k(samples, rate_hz))


def datagram_samples(datagrams: Iterable[bytes]) -> np.ndarray:
    """The samples of the app's audio datagrams, dropping any that is not 2048 bytes (as the recorder does)."""
    good = [protocol.decode_audio(d) for d in datagrams if len(d) == protocol.AUDIO_DATAGRAM_SIZE]
    return np.concatenate(good) if good else np.zeros(0, np.int16)


def session_heard(session: Any, recognizer: Recognizer | None = None) -> list[tuple[Heard, int, int]]:
    """The phrases in a session's ``/watch/audio_raw``, each with the host times (ns) it began and ended.

    Times come from :attr:`SessionData.audio_time_ns`, so they line up with the IMU's receive times
    even where audio datagrams were lost.
    """
    if len(session.audio) == 0:
        return []
    heard = hear(session.audio, protocol.AUDIO_SAMPLE_RATE_HZ, recognizer)
    last = len(session.audio) - 1

    def host_ns(seconds: float) -> int:
        return int(session.audio_time_ns[min(int(round(seconds * protocol.AUDIO_SAMPLE_RATE_HZ)), last)])

    return [(h, host_ns(h.start_s), host_ns(h.end_s)) for h in heard]


def voice_events(session: Any, recognizer: Recognizer | None = None) -> list[dict[str, Any]]:
    """The session's spoken markers as ``/demo/events`` dicts (``t_ns``, ``kind``, ``goal`` None).

    A ``start`` is placed where its phrase ends (people say it, then move), a ``stop`` or ``discard``
    where its phrase begins (said once the demo is over; the arm may already be moving back).
    """
    events = []
    for heard, begin_ns, end_ns in session_heard(session, recognizer):
        kind = MARKERS.get(heard.phrase)
        if kind is not None:
            events.append({"t_ns": end_ns if kind == "start" else begin_ns, "kind": kind, "goal": None})
    return events


def _decode(decoder: Any, piece: np.ndarray) -> tuple[float, int, list[Any]] | None:
    """Decode one utterance: (score in log units, frames, word segments), or None without a full path."""
    decoder.start_utt()
    decoder.process_raw(np.ascontiguousarray(piece, dtype=np.int16).tobytes(), full_utt=True)
    decoder.end_utt()
    hypothesis = decoder.hyp()
    # The bindings return the score as 1.0001**score: 0 when it underflows, which no path scores.
    if hypothesis is None or hypothesis.score <= 0.0:
        return None
    return math.log(hypothesis.score) / _LOG_BASE, decoder.n_frames(), list(decoder.seg())
