"""The greeting session's sound track: synthetic speech-like utterances over background noise.

An utterance is a source-filter vowel train, the classic formant synthesis of speech
science: a glottal pulse train at the speaker's pitch (with declination and jitter) plus
breath noise, shaped by a cascade of second-order formant resonators, one vowel per
syllable, under a syllabic amplitude envelope. No well-kept library synthesises speech
offline from pip without fetching voices, so this small synthesiser is written here.
"""

from __future__ import annotations

import os
import wave
from dataclasses import dataclass
from pathlib import Path

import numpy as np


def lfilter(b, a, x):
    """scipy.signal.lfilter, imported on first use: scipy.signal is slow to import, and every
    ``tlfd`` command would pay for it through the task registry."""
    from scipy.signal import lfilter as scipy_lfilter

    return scipy_lfilter(b, a, x)

SAMPLE_RATE = 16_000
SYLLABLE_S = 0.19  # a syllable of conversational speech lasts ~150-250 ms

# Formant frequencies (F1, F2, F3 in Hz) of a few vowels for an adult voice; a speaker's
# formant_scale (vocal-tract length) shifts them, ~1.2-1.3 for a child.
VOWELS = {
    "a": (730, 1090, 2440),
    "e": (530, 1840, 2480),
    "i": (270, 2290, 3010),
    "o": (570, 840, 2410),
    "u": (300, 870, 2240),
}
FORMANT_BANDWIDTHS = (90, 110, 170)


@dataclass(frozen=True)
class Voice:
    """A speaker: pitch, timbre (vocal-tract length), breathiness, loudness."""

    pitch_hz: float
    formant_scale: float = 1.0
    breathiness: float = 0.05
    loudness: float = 0.3


ROBOT_VOICE = Voice(pitch_hz=210.0, formant_scale=1.15, breathiness=0.02, loudness=0.35)


def syllable_count(text: str) -> int:
    """Vowel groups in the words: a rough, deterministic syllable count."""
    count, previous = 0, False
    for ch in text.lower():
        vowel = ch in "aeiouy"
        count += vowel and not previous
        previous = vowel
    return max(1, count)


def utterance_duration(text: str) -> float:
    return syllable_count(text) * SYLLABLE_S + 0.1


GREETING_SYLLABLES = ("hel", "lo", "ro", "bot", "hi", "hey")


def greeting_words(duration_s: float) -> str:
    """A greeting ("hel lo ro bot hi hey hel ...") of as many syllables as ``duration_s`` holds
    at conversational pace (at least two)."""
    count = max(2, int(round(duration_s / SYLLABLE_S)))
    return " ".join(GREETING_SYLLABLES[k % len(GREETING_SYLLABLES)] for k in range(count))


def _resonator(signal: np.ndarray, freq: float, bandwidth: float) -> np.ndarray:
    r = np.exp(-np.pi * bandwidth / SAMPLE_RATE)
    theta = 2 * np.pi * freq / SAMPLE_RATE
    a = [1.0, -2 * r * np.cos(theta), r * r]
    return lfilter([1.0 - r], a, signal)


def synthesize(text: str, voice: Voice, rng: np.random.Generator, duration_s: float | None = None) -> np.ndarray:
    """A mono float32 waveform of ``text`` spoken by ``voice``, ``duration_s`` long if given."""
    n_syl = syllable_count(text)
    duration = duration_s if duration_s is not None else utterance_duration(text)
    n = int(round(duration * SAMPLE_RATE))
    t = np.arange(n) / SAMPLE_RATE
    # Pitch: falls ~15% over the phrase (declination), with slow jitter.
    jitter = np.interp(t, np.linspace(0, duration, 8), rng.normal(0, 0.03, 8))
    f0 = voice.pitch_hz * (1.0 - 0.15 * t / max(duration, 1e-6)) * (1.0 + jitter)
    phase = np.cumsum(f0) / SAMPLE_RATE
    pulses = np.diff(np.floor(phase), prepend=0.0)  # one impulse per glottal cycle
    source = lfilter([1.0], [1.0, -0.95], pulses)  # glottal roll-off
    source = source / (np.abs(source).max() + 1e-9) + voice.breathiness * rng.normal(0, 1, n)

    vowels = rng.choice(list(VOWELS), size=n_syl)
    edges = np.linspace(0, n, n_syl + 1).astype(int)
    out = np.zeros(n)
    for k in range(n_syl):
        seg = source[edges[k]:edges[k + 1]]
        shaped = seg
        for freq, bw in zip(VOWELS[vowels[k]], FORMANT_BANDWIDTHS):
            shaped = _resonator(shaped, freq * voice.formant_scale, bw)
        m = len(seg)
        envelope = np.sin(np.pi * np.linspace(0, 1, m)) ** 0.6  # syllable rises and falls
        out[edges[k]:edges[k + 1]] = shaped * envelope
    out *= voice.loudness / (np.sqrt(np.mean(out ** 2)) + 1e-9) * 0.5
    return out.astype(np.float32)


@dataclass(frozen=True)
class RoomAcoustics:
    """A harder room (the greeting's acoustic perturbation axes): added background noise at
    ``snr_db`` to a speech level of ``speech_rms``, and reverberation of every sound with a
    reverberation time ``rt60_s`` (0: none). ``seed`` draws the noise and the room's response."""

    speech_rms: float
    snr_db: float | None = None
    rt60_s: float = 0.0
    seed: int = 0

    def impulse_response(self) -> np.ndarray:
        """A room's response: the direct sound, then exponentially decaying diffuse noise that
        falls 60 dB in ``rt60_s`` (a standard late-reverberation model, written here with numpy)."""
        n = int(self.rt60_s * SAMPLE_RATE)
        rng = np.random.default_rng([self.seed, 1])
        tail = rng.normal(0, 1, n) * np.exp(-6.91 * np.arange(n) / max(n, 1))
        tail[: int(0.005 * SAMPLE_RATE)] = 0.0  # the first reflections come after 5 ms
        response = np.concatenate([[1.0], 0.3 * tail / np.sqrt(max(np.sum(tail ** 2), 1e-12))])
        return response.astype(np.float32)

    def noise(self, n: int) -> np.ndarray:
        """Background noise (babble-like low-frequency rumble with hiss) at the asked SNR, drawn and
        filtered in float32, as the track holds it (a session's 50 s cost half the time in float64)."""
        white = np.random.default_rng([self.seed, 2]).standard_normal(n, dtype=np.float32)
        shaped = lfilter(np.float32([0.15]), np.float32([1.0, -0.9]), white)
        shaped += np.float32(0.3) * white
        rms = self.speech_rms / 10 ** (self.snr_db / 20)
        shaped *= np.float32(rms / (np.sqrt(np.mean(shaped.astype(np.float64) ** 2)) + 1e-12))
        return shaped


class SoundTrack:
    """A session's audio: utterances placed at their times over seeded background noise."""

    def __init__(self, duration_s: float, noise_level: float, rng: np.random.Generator,
                 acoustics: RoomAcoustics | None = None):
        n = int(np.ceil(duration_s * SAMPLE_RATE))
        white = rng.normal(0, 1, n)
        # Room noise: mostly low-frequency (a one-pole low-pass) with a little hiss.
        self.samples = (lfilter([0.05], [1.0, -0.95], white) * 2.0 + 0.2 * white) * noise_level
        self.samples = self.samples.astype(np.float32)
        self.acoustics = acoustics
        self._response = acoustics.impulse_response() if acoustics is not None and acoustics.rt60_s > 0 else None
        if acoustics is not None and acoustics.snr_db is not None:
            self.samples += acoustics.noise(n)

    def add(self, waveform: np.ndarray, start_s: float) -> None:
        if self._response is not None:
            from scipy.signal import fftconvolve

            waveform = fftconvolve(waveform, self._response).astype(np.float32)
        i = int(round(start_s * SAMPLE_RATE))
        end = min(len(self.samples), i + len(waveform))
        if end > i:
            self.samples[i:end] += waveform[: end - i]

    def trim(self, duration_s: float) -> None:
        self.samples = self.samples[: int(round(duration_s * SAMPLE_RATE))]

    def chunk(self, start_s: float, end_s: float) -> np.ndarray:
        """The samples between two times (what a microphone heard over a perception window)."""
        return self.samples[int(start_s * SAMPLE_RATE):int(end_s * SAMPLE_RATE)]

    def write_wav(self, path: str | Path) -> Path:
        """16-bit PCM mono WAV at 16 kHz, written atomically."""
        path = Path(path)
        tmp = path.with_name(f".{path.name}.tmp")
        pcm = (np.clip(self.samples, -1.0, 1.0) * 32767).astype("<i2")
        with wave.open(str(tmp), "wb") as wav:
            wav.setnchannels(1)
            wav.setsampwidth(2)
            wav.setframerate(SAMPLE_RATE)
            wav.writeframes(pcm.tobytes())
        os.replace(tmp, path)
        return path


def read_wav(path: str | Path) -> np.ndarray:
    """A mono 16 kHz WAV as float32 in [-1, 1]; ValueError naming the file if it is another kind."""
    with wave.open(str(path), "rb") as wav:
        if wav.getnchannels() != 1 or wav.getframerate() != SAMPLE_RATE or wav.getsampwidth() != 2:
            raise ValueError(f"{path}: expected 16-bit mono WAV at {SAMPLE_RATE} Hz")
        return np.frombuffer(wav.readframes(wav.getnframes()), dtype="<i2").astype(np.float32) / 32767
