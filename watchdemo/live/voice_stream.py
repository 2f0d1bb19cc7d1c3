"""Voice commands from the live audio stream, recognised in a process of their own.

pocketsphinx decodes an utterance in tens to hundreds of milliseconds, in C, holding the
interpreter: run in the recorder's loop it would delay the pose of every datagram that arrived
meanwhile. So the audio goes to a separate process (:class:`VoiceListener`), which runs the same
recogniser as ``watchdemo voice`` (:mod:`watchdemo.record.voice`) over a sliding window:

1. Resample and denoise each datagram as it comes (:class:`~watchdemo.record.microphone.MicrophoneStream`,
   the same stream the offline recogniser runs), keeping the last :data:`WINDOW_S` of both, with the
   host time each datagram arrived.
2. Every :data:`STEP_S` of new audio, cut the window into utterances as the offline recogniser does.
3. Decode each utterance that ended at least :data:`SETTLE_S` before the window's end (its end is
   final: the running floor and the bridging of gaps can no longer change it) and that was not
   decoded before; report the phrases heard, with the host times they began and ended.

A command is therefore acted on about ``SETTLE_S`` plus one step plus its decoding after it was
said (measured by ``experiments/bench_live.py``).
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import queue
import time
from typing import Any

import numpy as np

from watchdemo.record import protocol

#: Audio kept for cutting utterances, seconds: the running floor needs speech to be under half of it.
WINDOW_S = 6.0
#: New audio between two looks at the window, seconds.
STEP_S = 0.25
#: An utterance this long before the window's end is final: more than the gap bridged inside a
#: phrase plus the padding decoded with it (0.3 s each). Measured while developing (six phrases in
#: two voices at 10 dB SNR, three noise seeds): the same phrases were heard with 1.6, 0.8 and
#: 0.5 s, decided a median 1.70, 0.93 and 0.66 s after each phrase ended.
SETTLE_S = 0.7


@dataclasses.dataclass(frozen=True)
class HeardCommand:
    """A phrase heard live: what, its confidence, and host times (ns) it began, ended and was decided."""

    phrase: str
    margin: float
    start_ns: int
    end_ns: int
    decided_ns: int


class SlidingRecognizer:
    """Steps 1-3 of the module docstring, in whatever process runs it."""

    def __init__(self, recognizer: Any | None = None):
        from watchdemo.record.microphone import MicrophoneStream
        from watchdemo.record.voice import Recognizer

        self.recognizer = recognizer or Recognizer()
        self._microphone = MicrophoneStream(protocol.AUDIO_SAMPLE_RATE_HZ)
        self._heard = np.zeros(0, np.int16)  # the window at 16 kHz, as heard
        self._cleaned = np.zeros(0, np.int16)  # the same, denoised (trails by a few frames)
        self._speech = np.zeros(0, np.float32)  # RNNoise's speech probability per 10 ms frame of it
        self._arrivals: list[tuple[int, int]] = []  # (first sample's index at 44 kHz, receive_ns) per datagram
        self._first_s = 0.0  # absolute seconds of the window's first sample
        self._total = 0  # samples received (44 kHz)
        self._looked_at = 0
        self._decoded_until_s = -np.inf  # absolute seconds: utterances ending before it are done

    def push(self, receive_ns: int, samples: np.ndarray) -> list[HeardCommand]:
        """Add one datagram's samples; return the phrases that became final."""
        self._arrivals.append((self._total, int(receive_ns)))
        self._total += len(samples)
        self._add(*self._microphone.push(np.asarray(samples, dtype=np.int16)))
        if self._total - self._looked_at < STEP_S * protocol.AUDIO_SAMPLE_RATE_HZ:
            return []
        self._looked_at = self._total
        return self._look(SETTLE_S)

    def flush(self) -> list[HeardCommand]:
        """The stream has ended: decode what is left, up to its very end."""
        if self._total == 0:
            return []
        self._add(*self._microphone.push(np.zeros(0, np.int16), last=True))
        return self._look(0.0)

    def _add(self, heard: np.ndarray, cleaned: np.ndarray, speech: np.ndarray) -> None:
        """Append the microphone's new 16 kHz samples and keep the last :data:`WINDOW_S` of them."""
        from watchdemo.record.microphone import FRAME_SAMPLES, RATE_HZ

        self._heard = np.concatenate([self._heard, heard])
        self._cleaned = np.concatenate([self._cleaned, cleaned])
        self._speech = np.concatenate([self._speech, speech])
        # Whole frames only go, so that the window starts on a frame and frame k stays samples 160 k on.
        excess = (len(self._heard) - int(WINDOW_S * RATE_HZ)) // FRAME_SAMPLES * FRAME_SAMPLES
        if excess > 0:
            self._heard, self._cleaned = self._heard[excess:], self._cleaned[excess:]
            self._speech = self._speech[excess // FRAME_SAMPLES :]
            self._first_s += excess / RATE_HZ
            first = int(self._first_s * protocol.AUDIO_SAMPLE_RATE_HZ)
            self._arrivals = [a for a in self._arrivals if a[0] + 4096 > first]

    def _look(self, settle_s: float) -> list[HeardCommand]:
        from watchdemo.record.voice import PAD_S, RATE_HZ, utterances

        final_before = len(self._heard) / RATE_HZ - settle_s
        denoised_until = len(self._cleaned) / RATE_HZ - (PAD_S if settle_s else 0.0)
        pieces = [(start_s, end_s) for start_s, end_s in utterances(self._heard)
                  if end_s <= min(final_before, denoised_until) and self._first_s + start_s > self._decoded_until_s
                  and start_s >= PAD_S]
        heard = []
        for start_s, end_s in pieces:
            self._decoded_until_s = self._first_s + end_s
            found = self.recognizer.hear_piece(self._heard, self._cleaned, self._speech, start_s, end_s)
            if found is not None:
                heard.append(HeardCommand(found.phrase, float(found.margin), self._host_ns(self._first_s + found.start_s),
                                          self._host_ns(self._first_s + found.end_s), time.time_ns()))
        return heard

    def _host_ns(self, seconds: float) -> int:
        """The host time a sample arrived at (its datagram's receive time, plus its place in it)."""
        index = int(round(seconds * protocol.AUDIO_SAMPLE_RATE_HZ))
        starts = [a[0] for a in self._arrivals]
        k = max(int(np.searchsorted(starts, index, side="right")) - 1, 0)
        first, receive_ns = self._arrivals[k]
        return receive_ns + int((index - first) / protocol.AUDIO_SAMPLE_RATE_HZ * 1e9)


class VoiceListener:
    """A :class:`SlidingRecognizer` in a child process: :meth:`push` audio, :meth:`poll` for phrases."""

    def __init__(self) -> None:
        context = multiprocessing.get_context("spawn")
        self._audio = context.Queue()
        self._heard = context.Queue()
        self._ready = context.Event()
        self._process = context.Process(target=_serve, args=(self._audio, self._heard, self._ready), daemon=True,
                                        name="watchdemo-voice")
        self._process.start()

    def wait_ready(self, timeout_s: float = 60.0) -> bool:
        """Wait until the recogniser has loaded its model (a few seconds); False if it did not."""
        return self._ready.wait(timeout_s)

    def push(self, receive_ns: int, samples: np.ndarray) -> None:
        self._audio.put((int(receive_ns), np.asarray(samples, dtype=np.int16).tobytes()))

    def poll(self) -> list[HeardCommand]:
        """The phrases decided since the last poll."""
        found = []
        while True:
            try:
                found.append(HeardCommand(**self._heard.get_nowait()))
            except queue.Empty:
                return found

    def close(self) -> list[HeardCommand]:
        """Stop the process after it has gone through the audio it was sent; return what it still heard."""
        self._audio.put(None)
        self._process.join(timeout=30)
        if self._process.is_alive():
            self._process.kill()
        found = self.poll()
        self._audio.close()
        self._heard.close()
        return found


def _serve(audio: Any, heard: Any, ready: Any) -> None:
    listener = SlidingRecognizer()
    ready.set()
    while True:
        item = audio.get()
        if item is None:
            break
        receive_ns, data = item
        for found in listener.push(receive_ns, np.frombuffer(data, dtype=np.int16)):
            heard.put(dataclasses.asdict(found))
    for found in listener.flush():
        heard.put(dataclasses.asdict(found))
