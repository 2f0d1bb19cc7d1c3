"""The watch's microphone as the recogniser hears it: resampled to 16 kHz and denoised, as a stream.

Two steps, each a well-kept library, run as one stream (:class:`MicrophoneStream`) so that a
recording decoded offline (``watchdemo voice``) and the live stream decoded as it arrives
(``watchdemo live``) are the same audio, sample for sample, whatever the chunks:

1. Resample to pocketsphinx's 16 kHz with libsoxr (``soxr.ResampleStream``: chunked output equals
   one pass, its delay compensated).
2. Denoise with RNNoise (Xiph's recurrent noise suppressor, through ``pyrnnoise``), which runs on
   10 ms frames at 48 kHz: up 3x with soxr, RNNoise, down again. Its output lags its input by
   :data:`RNNOISE_DELAY` samples, which the stream takes out, so denoised sample ``i`` is heard sample
   ``i``. RNNoise also says how likely each frame holds speech; frame ``k`` is 16 kHz samples
   ``160 k`` to ``160 (k + 1)``.

RNNoise replaced spectral subtraction against a running minimum, written here: in white and pink
noise it keeps words the subtraction lost (best phrase, nothing rejected, six of the benchmark's
held-out voices in draws of their own: 93/95% against 85/88%), but in babble it mutes the speaker
with the crowd, which the recogniser guards against (:data:`watchdemo.record.voice.MAX_SUPPRESSION_DB`).
It costs about 0.35 ms of one core per 10 ms frame (3.5% of a core in real time).
"""

from __future__ import annotations

import ctypes

import numpy as np

#: pocketsphinx's sample rate, and what this stream puts out.
RATE_HZ = 16_000
#: RNNoise's own rate and frame, samples (10 ms).
RNNOISE_RATE_HZ = 48_000
RNNOISE_FRAME = 480
#: RNNoise's output lags its input by two frames (measured against a gated chirp: 958 samples).
RNNOISE_DELAY = 2 * RNNOISE_FRAME
#: 16 kHz samples per RNNoise frame (10 ms).
FRAME_SAMPLES = RNNOISE_FRAME * RATE_HZ // RNNOISE_RATE_HZ
#: Samples resampled per call when a whole recording goes through (an hour need not fit in memory twice).
_BLOCK = 1 << 20


def _soxr_stream(in_rate: int, out_rate: int):
    import soxr

    return soxr.ResampleStream(in_rate, out_rate, 1, dtype="float32")


def _int16(samples: np.ndarray) -> np.ndarray:
    return np.clip(np.round(samples), -32768, 32767).astype(np.int16)


class MicrophoneStream:
    """Mono 16-bit PCM at ``rate_hz`` in, 16 kHz PCM out twice, as heard and denoised, and RNNoise's
    speech probability per 10 ms frame.

    :meth:`push` chunks of any size and get back what became final; ``last=True`` flushes the rest,
    after which both audio outputs have exactly as many samples as one resampling of everything
    pushed, and the probabilities one per started frame of it.

    Args:
        rate_hz: the input's sample rate (the watch sends 44,000 Hz).
    """

    def __init__(self, rate_hz: int):
        from pyrnnoise import rnnoise

        self._lib = rnnoise.lib
        self._to_16k = _soxr_stream(int(rate_hz), RATE_HZ) if int(rate_hz) != RATE_HZ else None
        self._up = _soxr_stream(RATE_HZ, RNNOISE_RATE_HZ)
        self._down = _soxr_stream(RNNOISE_RATE_HZ, RATE_HZ)
        self._state = self._lib.rnnoise_create(None)
        self._pending = np.zeros(0, np.float32)  # 48 kHz samples short of a whole frame
        self._lag = RNNOISE_DELAY  # RNNoise's leading samples still to drop (whole frames)
        self._frames = 0  # speech probabilities put out
        self._heard = 0  # 16 kHz samples put out as heard
        self._cleaned = 0  # and denoised
        self._done = False

    def push(self, samples: np.ndarray, last: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Add samples; return the new 16 kHz samples (as heard, denoised; int16) and speech
        probabilities (float32, one per 10 ms frame).

        The denoised output trails the heard one by about 30 ms until ``last`` flushes it.
        """
        if self._done:
            raise RuntimeError("this MicrophoneStream was flushed; start a new one")
        x = np.asarray(samples, dtype=np.float32)
        heard = self._to_16k.resample_chunk(x, last=last) if self._to_16k is not None else x
        heard = _int16(heard)
        self._heard += len(heard)
        frames = np.concatenate([self._pending, self._up.resample_chunk(heard.astype(np.float32), last=last)])
        if last:  # zeros push RNNoise's lag out, and fill the last frame
            tail = RNNOISE_DELAY + (-(len(frames) + RNNOISE_DELAY)) % RNNOISE_FRAME
            frames = np.concatenate([frames, np.zeros(tail, np.float32)])
        whole = len(frames) // RNNOISE_FRAME * RNNOISE_FRAME
        self._pending = frames[whole:]
        cleaned, speech = self._rnnoise(frames[:whole])
        drop = min(self._lag, len(cleaned))  # whole frames: both are
        self._lag -= drop
        speech = speech[drop // RNNOISE_FRAME :]
        cleaned = _int16(self._down.resample_chunk(cleaned[drop:], last=last))
        if last:
            cleaned = np.concatenate([cleaned, np.zeros(max(self._heard - self._cleaned - len(cleaned), 0), np.int16)])
            cleaned = cleaned[: self._heard - self._cleaned]
            speech = speech[: max(-(-self._heard // FRAME_SAMPLES) - self._frames, 0)]
            self.close()
        self._cleaned += len(cleaned)
        self._frames += len(speech)
        return heard, cleaned, speech

    def close(self) -> None:
        """Free RNNoise's state (a flushed stream does so itself)."""
        if not self._done:
            self._lib.rnnoise_destroy(self._state)
            self._done = True

    def __del__(self) -> None:
        if hasattr(self, "_done"):
            self.close()

    def _rnnoise(self, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """RNNoise over whole 480-sample frames, in int16 scale, float32 in and out, and its speech
        probability of each frame."""
        out = np.ascontiguousarray(frames, dtype=np.float32).copy()
        speech = np.empty(len(out) // RNNOISE_FRAME, np.float32)
        pointer = ctypes.POINTER(ctypes.c_float)
        for k, start in enumerate(range(0, len(out), RNNOISE_FRAME)):
            frame = out[start : start + RNNOISE_FRAME]
            speech[k] = self._lib.rnnoise_process_frame(self._state, frame.ctypes.data_as(pointer), frame.ctypes.data_as(pointer))
        return out, speech


def to_16k(samples: np.ndarray, rate_hz: int) -> np.ndarray:
    """Mono int16 PCM at ``rate_hz`` resampled to 16 kHz (step 1 alone), in blocks."""
    samples = np.asarray(samples, dtype=np.int16)
    if int(rate_hz) == RATE_HZ:
        return samples.copy()
    stream = _soxr_stream(int(rate_hz), RATE_HZ)
    parts = [stream.resample_chunk(samples[start : start + _BLOCK].astype(np.float32)) for start in range(0, len(samples), _BLOCK)]
    parts.append(stream.resample_chunk(np.zeros(0, np.float32), last=True))
    return _int16(np.concatenate(parts))


def denoise(samples_16k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """16 kHz int16 PCM denoised (step 2), through one :class:`MicrophoneStream`: as many samples out
    as in, and RNNoise's speech probability per 10 ms frame."""
    stream = MicrophoneStream(RATE_HZ)
    samples_16k = np.asarray(samples_16k, dtype=np.int16)
    parts = [stream.push(samples_16k[start : start + _BLOCK]) for start in range(0, len(samples_16k), _BLOCK)]
    parts.append(stream.push(np.zeros(0, np.int16), last=True))
    return np.concatenate([p[1] for p in parts]), np.concatenate([p[2] for p in parts])
