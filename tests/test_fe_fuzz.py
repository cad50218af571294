"""Fuzz the reader: truncations and byte/token mutations of valid files raise FeError or load."""

import os
import random
import signal

import pytest

from lisfem.evolver import FeError, load_fe, parse_commands

FILES = os.path.join(os.path.dirname(__file__), "fe_files")
SOURCES = [open(os.path.join(FILES, f)).read()
           for f in ("slidestr.fe", "sessile2d.fe", "bubble.fe")]
TOKENS = ["-", "+", "*", "/", "^", "(", ")", "{", "}", "[", "]", "=", ":=", "?", ":", ",", ";",
          "\n", " ", "\\\n", "/*", "*/", "//", '"', "#define X", "#include", "x", "y", "pi",
          "sqrt(", "1e308", "0x", "11b", ".", "..", "vertices", "edges", "faces", "bodies",
          "read", "constraint", "fixed", "volume", "tension", "AXISYMMETRIC", "-1", "0", "99",
          "1e400", "log(0)", "energy", "content", "e1", "c1", "global", "gogo", "g", "\x00",
          "\xff", "é"]


class _Timeout(Exception):
    pass


def _mutate(rng, text):
    kind = rng.randrange(4)
    if kind == 0:                                    # truncation
        return text[:rng.randrange(len(text) + 1)]
    if kind == 1:                                    # byte mutations
        b = bytearray(text.encode("utf-8", "replace"))
        for _ in range(rng.randint(1, 4)):
            b[rng.randrange(len(b))] = rng.randrange(256)
        return b.decode("utf-8", "replace")
    if kind == 2:                                    # token insertions
        for _ in range(rng.randint(1, 3)):
            i = rng.randrange(len(text) + 1)
            text = text[:i] + rng.choice(TOKENS) + text[i:]
        return text
    words = text.split(" ")                          # token deletions / swaps
    for _ in range(rng.randint(1, 3)):
        i = rng.randrange(len(words))
        if rng.random() < 0.5:
            del words[i]
        else:
            j = rng.randrange(len(words))
            words[i], words[j] = words[j], words[i]
    return " ".join(words)


def _guard(seconds):
    def handler(signum, frame):
        raise _Timeout()
    old = signal.signal(signal.SIGALRM, handler)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    return old


@pytest.mark.parametrize("seed", range(4))
def test_fuzz_reader(seed):
    rng = random.Random(1234 + seed)
    ok = bad = 0
    for case in range(100):
        text = _mutate(rng, rng.choice(SOURCES))
        old = _guard(2.0)
        try:
            load_fe(text)
            ok += 1
        except FeError as exc:
            assert str(exc).startswith(f"{exc.path}:{exc.line}:{exc.column}: ")
            bad += 1
        except _Timeout:
            pytest.fail(f"reader hung on case {case} (seed {seed}):\n{text}")
        except Exception as exc:             # pragma: no cover - the failure we look for
            pytest.fail(f"{type(exc).__name__}: {exc} on case {case} (seed {seed}):\n{text}")
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)
    assert ok + bad == 100 and bad > 10


def test_fuzz_commands():
    rng = random.Random(99)
    base = "gogo := { r; {g 10; V;} 40 }; print total_energy; printf \"%g\\n\", body[1].volume"
    for case in range(200):
        text = _mutate(rng, base)
        old = _guard(2.0)            # a time limit per case: a hang fails, it does not stall
        try:
            parse_commands(text)
        except FeError:
            pass
        except _Timeout:
            pytest.fail(f"the command parser hung on case {case}:\n{text}")
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)
