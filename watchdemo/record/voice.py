"""Offline voice commands in the watch's microphone stream: pocketsphinx, restricted to a few phrases.

The paper's four robot commands (:data:`COMMANDS`) and three recording markers (:data:`MARKERS`),
found in 16-bit PCM of any rate (the watch sends 44,000 Hz) in five steps, chosen on synthetic
speech (``watchdemo.sim.speech``) and measured as a whole by ``experiments/voice_commands.py``:

1. Resample to pocketsphinx's 16 kHz (libsoxr, :mod:`watchdemo.record.microphone`).
2. Cut the audio into utterances by energy (:func:`utterances`): 10 ms frames whose 250-4000 Hz
   energy is :data:`RISE_DB` above the running median of the last and next 1.5 s. The median
   follows steady noise and babble alike, where a fixed or low-percentile floor lets babble merge
   everything into one long piece. Commands are said on their own, so pieces longer than
   :data:`MAX_UTTERANCE_S` are ordinary speech and are not decoded.
3. Take the noise out (:func:`~watchdemo.record.microphone.denoise`: RNNoise), except where
   RNNoise took the words out with it: in babble, other people's speech, it mutes the speaker too
   (10-30 dB of a command at 10-40 dB SNR), so an utterance that lost more than
   :data:`MAX_SUPPRESSION_DB` where RNNoise heard speech is decoded as it came. The cutting of
   step 2 sees the audio as it came.
4. Decode each utterance, with :data:`PAD_S` either side, three times: against a grammar of the
   phrases (which phrase fits best, and where), against the same grammar without that phrase (the
   best rival), and against any sequence of phones (what else it could have been).
5. The phrase is heard when its confidence, a logistic regression over how far its score beats the
   phone loop's and the rival's, how far its length is from the phrase's usual one, and the length
   of the utterance (:data:`CONFIDENCE_WEIGHTS`), reaches the threshold of the pronunciation it
   was heard in (:data:`THRESHOLDS`, :data:`EXTRA_PRONUNCIATIONS`).
   Measured while developing, on the tuning voices: the phone-loop margin alone, the old rule, kept
   52% of commands at 5.5 false ones per 10 minutes; all the features 69% at 2.2. A margin over
   pocketsphinx's general English model added nothing and cost 330 ms per utterance.

Held out (eight other voices, six of espeak-ng's and two of flite's recorded speakers, at
130/160/190 wpm, 504 commands and markers, 10.5 minutes of other speech and noise;
``nice -n 15 .venv/bin/python experiments/voice_commands.py``, ``experiments/results/voice_commands.json``):
67% heard (91/63/48% at 20/10/5 dB SNR; white and pink noise 83/86%, babble 33%), two taken for
another phrase, 3.8 false commands per 10 minutes, three of them "go back" (the tuning voices: 74%,
0.9), 200 ms per utterance on two busy cores. With one threshold per phrase instead of one per
pronunciation, and pieces of 0.15 s at least: 62% heard ("go back" 42%, now 69%; "stop" 51%, now
57%), 1.9 false. The recogniser before RNNoise (spectral subtraction, no Scottish "back"), fitted
the same way on the same benchmark: 48% heard, 3.8 false per 10 minutes. The closed-set ceiling,
every utterance's best phrase with nothing rejected, is 85% (98/83/74%), so no rejection reaches
the targets (97%, 1 per 10 minutes) below 20 dB: pocketsphinx's acoustic model, trained on clean
speech, loses words in noise and above all in other people's speech.
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Any, Iterable, Sequence

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d, percentile_filter, uniform_filter1d

from watchdemo.record import protocol
from watchdemo.record.microphone import RATE_HZ, denoise, to_16k

#: The paper's robot commands.
COMMANDS = ("stop", "follow me", "open gripper", "go back")
#: Recording markers, by the ``/demo/events`` kind each stands for. Measured while developing, best
#: phrase with nothing rejected, the four commands and three markers, tuning voices at 130/160/190
#: wpm, 20/10/5 dB SNR, 54 of each phrase: "start demo", "end demo", "discard demo" 81.5% of markers
#: ("discard demo" 61%: "start demo" for it); "begin recording", "finish recording", "delete
#: recording" 86.5% (85/85/89%), the commands as well heard with either (83%). One-word markers
#: ("record now", "finished", "cancel that": 83%) and others ("scrap that" 48%, "that's a wrap" 57%)
#: did worse. Held out the ranking is not confirmed: with nothing rejected "finish recording" came
#: out as "delete recording" 22 times in 54 (with the thresholds, 0 times), and the old markers'
#: ceiling was 84% to these 82%: with this pipeline, tuned at 160 wpm only and false cost 5, the old
#: markers gave 58% heard at 6.7 false per 10 minutes, these 56% at 3.3 (measured while developing).
MARKERS = {"begin recording": "start", "finish recording": "stop", "delete recording": "discard"}
#: The marker phrase of each event kind.
MARKER_PHRASES = {kind: phrase for phrase, kind in MARKERS.items()}
#: Every phrase the recogniser listens for.
PHRASES = COMMANDS + tuple(MARKERS)
#: Pronunciations beyond the dictionary's, each a variant ``phrase/accent`` with a confidence offset
#: and a threshold of its own (:data:`CONFIDENCE_BIAS`, :data:`THRESHOLDS`): British "stop" (the
#: dictionary has only American AA) and Scottish and Northern "back", with the open /a/ that the
#: American model hears as AA. Measured while developing, tuning voice ``en-gb-scotland``, "go back"
#: at 20 dB: confidence 0.0 without it (under every threshold: virtual people in that voice could
#: not send the robot back), 3.1-3.7 with it; ``en-gb`` 0.8-3.9 before, 2.7-3.8 after; American
#: voices unchanged. With one threshold per phrase, the other speech that the Scottish "back" lets
#: through raised "go back"'s threshold from 1.06 to 2.4, and held-out American voices lost their
#: "go back" (the intervention's two failures at 85% placed): hence thresholds per variant.
EXTRA_PRONUNCIATIONS = {"stop/british": "S T AO P", "go back/scottish": "G OW B AA K"}
#: Every pronunciation the recogniser tells apart: each phrase as the dictionary says it (named by
#: the phrase) and :data:`EXTRA_PRONUNCIATIONS`.
VARIANTS = PHRASES + tuple(EXTRA_PRONUNCIATIONS)


def phrase_of(variant: str) -> str:
    """The phrase a pronunciation variant says (``"go back/scottish"``: ``"go back"``)."""
    return variant.split("/")[0]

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
#: Speech pieces closer than this are one utterance (the closure in "stop", the gap in "begin recording").
BRIDGE_S = 0.3
#: Shorter pieces are clicks, not words. Measured while developing, tuning voices: the vowel of a
#: fast "stop" in white noise at 5-10 dB stands :data:`RISE_DB` above the floor for only 0.12-0.13 s,
#: so at 0.15 s 9 of 72 "stop"s were never decoded (decoded, they scored 2.5-4, over the threshold).
MIN_UTTERANCE_S = 0.1
#: Longer pieces are sentences, not commands (the longest phrase, "finish recording" at 130 wpm in
#: the slowest espeak-ng voice, lasts 1.4 s).
MAX_UTTERANCE_S = 2.5
#: Audio decoded either side of an utterance: weak consonants at its ends fall below the threshold.
#: In denoised audio the grammar can stretch a phrase over this padding, so its times can be up to
#: this early or late (tests/test_voice.py: "go back" 0.31 s early at 20 dB).
PAD_S = 0.3
#: Beam widths of the grammar search: with the defaults (1e-48) the right phrase is pruned for voices
#: far from the acoustic model's (measured while developing: British "stop" came out as "open").
GRAMMAR_BEAMS = {"beam": 1e-80, "wbeam": 1e-60, "pbeam": 1e-80}
#: An utterance that denoising made this much quieter lost words, not just noise: with the speech 5 dB
#: or more above the noise, taking all the noise out takes at most 1.2 dB. Measured while developing
#: (84 utterances per noise kind in six of the benchmark's held-out voices, other draws than its
#: own, so this choice saw those voices; best phrase with nothing rejected): RNNoise everywhere
#: 93/95/39% right in white/pink/babble noise, the spectral subtraction it replaced 85/88/74%, raw
#: audio 73/75/68%, RNNoise with this guard 93/95/67% (3 dB and 6 dB alike: the guard fires in
#: babble, never in the others).
MAX_SUPPRESSION_DB = 6.0
#: ... and RNNoise itself heard speech there: its mean speech probability over the utterance (0.8-0.97
#: for commands in any noise at 5-20 dB and for babble alone; random full-scale PCM bursts, which it
#: rightly silences, 0.02-0.25), so noise it took out is never decoded as it came.
MIN_SPEECH_PROBABILITY = 0.5
#: The features of an utterance that the confidence weighs (:data:`CONFIDENCE_WEIGHTS`): grammar
#: score over the phone loop's and over the best other phrase's, per frame (log base 1.0001, capped
#: at 20); how far the phrase's length is from its usual (|log ratio| to :data:`EXPECTED_FRAMES`);
#: the part of the decoded audio the phrase covers; the decoded audio's length, seconds.
FEATURES = ("over_phones", "over_second", "length_deviation", "phrase_fraction", "seconds")
#: Median length of each phrase in frames, right decodes of the tuning voices.
EXPECTED_FRAMES = {
    "stop": 41.5, "follow me": 61.0, "open gripper": 80.0, "go back": 56.0,
    "begin recording": 102.0, "finish recording": 99.0, "delete recording": 99.0,
}
#: Logistic regression of "this is the phrase said" on :data:`FEATURES`, fitted on the tuning voices
#: by experiments/voice_commands.py (L2 0.01 on standardised features and the pronunciations'
#: offsets): the log odds are ``CONFIDENCE_BIAS[variant] + sum(weight * feature)``. Measured while developing
#: (tuning set, 126 commands, 9 minutes of other speech and noise, one threshold): margin over the
#: phone loop alone kept 52% of commands at 5.5 false per 10 minutes; adding the other features 69%
#: at 2.2. A score over pocketsphinx's general English model added nothing and cost 330 ms per
#: utterance, so it is gone. Held out, the benchmark's: 70% at 7.6 false per 10 minutes at the
#: thresholds of false cost 20, where the phone-loop margin alone, tuned the same way, hears 65% at 8.6.
CONFIDENCE_WEIGHTS = (0.157, 0.095, -1.405, -0.55, -1.031)
CONFIDENCE_BIAS = {
    "stop": 2.644, "follow me": 2.905, "open gripper": 2.1, "go back": 2.484,
    "begin recording": 2.739, "finish recording": 2.641, "delete recording": 2.029,
    "stop/british": 2.854, "go back/scottish": 2.368,
}
#: Minimum confidence (log odds, :data:`CONFIDENCE_WEIGHTS`) per pronunciation (:data:`VARIANTS`):
#: experiments/voice_commands.py's operating point, tuned on its eight tuning voices where a false
#: command costs 20 missed ones (77% heard there, 0.9 false per 10 minutes; 12.3 per 10 minutes
#: across halves of the tuning set, each half's thresholds scored on the other), each raised by
#: 0.25 (74%, 0.9; 11.3 across halves). Held out: 67% heard, 3.8 false per 10 minutes. Stricter thresholds trade
#: commands for false ones (+1.0: 64% heard across the halves at 1.9), and with +1.0 the
#: intervention's virtual people placed 70%, not 95%, missing "stop" three times over
#: (``MODULE_RAISE`` there).
THRESHOLDS = {
    "stop": 1.184, "follow me": 0.834, "open gripper": 1.841, "go back": 0.824,
    "begin recording": 0.325, "finish recording": 0.368, "delete recording": 2.089,
    "stop/british": 1.425, "go back/scottish": 2.343,
}

_LOG_BASE = math.log(1.0001)
_CAP = 20.0  # features over a rival are capped here (log base 1.0001 per frame)


@dataclasses.dataclass(frozen=True)
class Heard:
    """A phrase the recogniser heard.

    Attributes:
        variant: how it was said, one of :data:`VARIANTS` (the phrase itself, or an extra
            pronunciation); :attr:`phrase` is the phrase it says.
        start_s, end_s: where it was said, seconds from the start of the audio given.
        margin: its confidence, the log odds that it is the phrase said (at least its threshold;
            :data:`CONFIDENCE_WEIGHTS`).
        features: what the confidence weighed, in the order of :data:`FEATURES`.
    """

    variant: str
    start_s: float
    end_s: float
    margin: float
    features: tuple[float, ...] = ()

    @property
    def phrase(self) -> str:
        """One of :data:`PHRASES`."""
        return phrase_of(self.variant)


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
    """pocketsphinx with the phrase grammar, a phone loop and a confidence (see the module docstring).

    Args:
        phrases: the phrases to listen for (default :data:`PHRASES`); words must be in the dictionary.
        thresholds: minimum confidence per pronunciation variant (default :data:`THRESHOLDS`).
    """

    def __init__(self, phrases: Sequence[str] = PHRASES, thresholds: dict[str, float] | None = None):
        from pocketsphinx import Decoder, get_model_path

        model = get_model_path()
        self.thresholds = {**THRESHOLDS, **(thresholds or {})}
        self._grammar = Decoder(
            hmm=os.path.join(model, "en-us", "en-us"), dict=os.path.join(model, "en-us", "cmudict-en-us.dict"),
            loglevel="FATAL", bestpath=False, **GRAMMAR_BEAMS,
        )
        self._variants: dict[str, str] = {}  # grammar word -> pronunciation variant
        for phrase in phrases:
            words = [self._grammar.lookup_word(word) for word in phrase.split()]
            if None in words:
                raise ValueError(f"{phrase!r}: not every word is in pocketsphinx's dictionary")
            extra = {v: sound for v, sound in EXTRA_PRONUNCIATIONS.items() if phrase_of(v) == phrase}
            for number, (variant, sound) in enumerate({phrase: " ".join(words), **extra}.items()):
                token = f"cmd_{phrase.replace(' ', '_')}_{number}"
                self._grammar.add_word(token, sound, True)
                self._variants[token] = variant

        def grammar(tokens: Iterable[str]) -> str:
            return f"#JSGF V1.0;\ngrammar commands;\npublic <command> = {' | '.join(tokens)};\n"

        self._grammar.add_jsgf_string("commands", grammar(self._variants))
        # Each phrase's rivals: the grammar without it, for the score of the best other phrase.
        self._phrases = list(dict.fromkeys(map(phrase_of, self._variants.values())))
        for number, phrase in enumerate(self._phrases):
            rivals = [t for t, v in self._variants.items() if phrase_of(v) != phrase]
            if rivals:
                self._grammar.add_jsgf_string(f"rivals_{number}", grammar(rivals))
        self._grammar.add_allphone_file("phones", os.path.join(model, "en-us", "en-us-phone.lm.bin"))

    def recognize(self, samples_16k: np.ndarray) -> list[Heard]:
        """The phrases heard in 16 kHz int16 audio, in time order (cut on the audio, decoded denoised)."""
        samples_16k = np.asarray(samples_16k, dtype=np.int16)
        pieces = utterances(samples_16k)
        if not pieces:
            return []
        cleaned, speech = denoise(samples_16k)
        return [found for start_s, end_s in pieces
                if (found := self.hear_piece(samples_16k, cleaned, speech, start_s, end_s)) is not None]

    def hear_piece(self, heard_16k: np.ndarray, cleaned_16k: np.ndarray, speech: np.ndarray, start_s: float,
                   end_s: float) -> Heard | None:
        """The phrase heard in one utterance (:data:`PAD_S` either side), if its confidence reaches its
        threshold; times from the start of the audio. ``cleaned_16k`` and ``speech`` are ``heard_16k``
        denoised and RNNoise's speech probability per 10 ms frame; the denoised audio is decoded unless
        RNNoise took the words out with the noise (step 3)."""
        lo, hi = max(int((start_s - PAD_S) * RATE_HZ), 0), int((end_s + PAD_S) * RATE_HZ)
        spoken = slice(int(start_s * RATE_HZ), int(end_s * RATE_HZ))
        muted = _level_db(cleaned_16k[spoken]) - _level_db(heard_16k[spoken]) < -MAX_SUPPRESSION_DB
        frames = speech[int(start_s / FRAME_S) : int(end_s / FRAME_S) + 1]
        words_there = len(frames) > 0 and float(np.mean(frames)) >= MIN_SPEECH_PROBABILITY
        found = self.decode((heard_16k if muted and words_there else cleaned_16k)[lo:hi])
        if found is None or found.margin < self.thresholds[found.variant]:
            return None
        offset = lo / RATE_HZ
        return dataclasses.replace(found, start_s=found.start_s + offset, end_s=found.end_s + offset)

    def decode(self, piece: np.ndarray) -> Heard | None:
        """The best phrase for one utterance, as it is (no :func:`denoise`), and its confidence."""
        self._grammar.activate_search("commands")
        grammar = _decode(self._grammar, piece)
        if grammar is None:
            return None
        score, frames, segments = grammar
        words = [s for s in segments if s.word in self._variants]
        if not words:
            return None
        variant = self._variants[words[0].word]
        phrase = phrase_of(variant)
        frames = max(frames, 1)
        # A rival without a full path (nothing else fits) is as far behind as the cap.
        over = []
        for search in ("phones", f"rivals_{self._phrases.index(phrase)}"):
            if search != "phones" and len(self._phrases) == 1:
                rival = None
            else:
                self._grammar.activate_search(search)
                rival = _decode(self._grammar, piece)
            over.append(_CAP if rival is None else min((score - rival[0]) / frames, _CAP))
        first, last = words[0], words[-1]
        phrase_frames = last.end_frame + 1 - first.start_frame
        features = (
            over[0], over[1], abs(math.log(max(phrase_frames, 1) / EXPECTED_FRAMES.get(phrase, phrase_frames))),
            phrase_frames / frames, frames * FRAME_S,
        )
        confidence = CONFIDENCE_BIAS.get(variant, 0.0) + sum(w * f for w, f in zip(CONFIDENCE_WEIGHTS, features))
        return Heard(variant, first.start_frame * FRAME_S, (last.end_frame + 1) * FRAME_S, confidence, features)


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


def _level_db(samples: np.ndarray) -> float:
    return 10.0 * math.log10(float(np.mean(np.square(samples, dtype=np.float64))) + 1e-9) if len(samples) else -90.0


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
