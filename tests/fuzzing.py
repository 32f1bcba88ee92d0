"""Property-based fuzzing of the bad-input rules (docs/reliability.md, "Fuzzing"): the two
budgets a property runs under, the values generated, how a generated command is run, and what
its outcome must be."""

from __future__ import annotations

import contextlib
import io
import random
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from mocha_torch.cli import main
from tiny_run import snapshot

_QUIET = {"deadline": None, "database": None, "print_blob": True,
          "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large]}
CI_BUDGET = settings(derandomize=True, **_QUIET)
"""The plain suite's: the same examples on every run."""
LONG_BUDGET = settings(**_QUIET)
"""`pytest -m fuzz`'s: fresh random examples on every run."""


def fuzz(ci: int, long: int, **strategies):
    """Two tests of the decorated property over `strategies`: `ci` derandomised examples (the
    plain suite) and `long` random ones (marked `fuzz`, deselected unless `-m fuzz`)."""
    def tests(check):
        return (settings(CI_BUDGET, max_examples=ci)(given(**strategies)(check)),
                pytest.mark.fuzz(settings(LONG_BUDGET, max_examples=long)(given(**strategies)(check))))
    return tests


class Accepted(Exception):
    """Raised in place of slow work (training, a search's rollouts): the input passed every check."""


def accept(*args, **kwargs):
    """Stands in for the constructor of slow work: raises `Accepted`."""
    raise Accepted


# --- values --------------------------------------------------------------------------------

INT_EDGES = [-(2**64), -(2**63) - 1, -(2**63), -(2**31), -1, 0, 1, 2, 3, 2**31, 2**63 - 1, 2**63, 2**64, 10**30]
"""At and past the bounds (a count's largest valid values, which run out of memory or time, are not here)."""
ODD_NUMBERS = ["nan", "NaN", "-nan", "inf", "-inf", "Infinity", "1e400", "-1e400", "1e-400", "-0", "-0.0", "0.5",
               "1.5", "2.0", "1e3", "1E3", "0x10", "1_000", "+1", "\u0661", "", " ", "true", "None", "[1]", "2**3",
               "1,2", "9" * 400, "x" * 5000, "\udcff"]
"""Texts a number option gets: NaN and inf, past float range, wrong types, empty, huge, not UTF-8."""
DEVICES = st.sampled_from(["cpu", "cuda", "cuda:0", "cuda:x", "tpu", "meta", "CPU", "", "0", "-1", "\udcff"])
SCRATCH_FILES = {"a-file": b"not a folder", "empty": b"", "binary": random.Random(0).randbytes(256),
                 "\udcff": b"\xff\xfe not UTF-8"}
"""The files of every scratch folder (`\udcff`: a name that is not UTF-8), for PATHS."""
PATHS = st.sampled_from(["{tmp}/missing", "{tmp}/missing/x", "{tmp}", "{tmp}/a-file", "{tmp}/a-file/x", "{tmp}/empty",
                         "{tmp}/binary", "{tmp}/\udcff", "{tmp}/\udcfe/x", "/proc/version", "/proc/mocha-torch/x",
                         "/dev/full", "/dev/null", "", ".", "{run}", "{run}/checkpoint.pt", "{run}/config.json",
                         "{run}/history.jsonl", "{run}/tensorboard"])
"""Paths an option gets: missing, a file, a folder, under a file, not UTF-8, unwritable even for root."""
ROBOT_FILES = st.sampled_from([b"", b"R = 5", b"raise RuntimeError('broken robot')", b"import nowhere", b"def f(:",
                               b"\xff\xfe", b"R = None", b"1 / 0"])
"""What the robot file `{tmp}/robot.py` of ROBOTS holds: nothing that defines a robot."""
ROBOTS = st.one_of(st.just("cheetah"), st.sampled_from([
    "walker", "hopper", "spider", "", "CHEETAH", " cheetah", "\udcff", ":R", "{tmp}/a-file:R", "{tmp}/missing.py:R",
    "{tmp}/robot.py", "{tmp}/robot.py:R", "{tmp}/robot.py:", "{tmp}/robot.py:\udcff", "{tmp}/robot.py:R:S",
    "{tmp}/binary:R"]))
"""A robot argument: mostly the tiny run's, else another, an unknown one or a robot file that defines none."""


def number_texts(valid: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    """A number option's text: `valid` (cheap values) or one at or past a bound, or not a number."""
    return st.one_of(valid, st.sampled_from(INT_EDGES).map(str), st.sampled_from(ODD_NUMBERS),
                     st.floats().map(repr), st.text(max_size=12))


def one(values: st.SearchStrategy[str]) -> st.SearchStrategy[list[str]]:
    """The values of an option that takes one."""
    return values.map(lambda v: [v])


def paths(*good: str) -> st.SearchStrategy[list[str]]:
    """A path option's value: one of `good` or of PATHS."""
    return one(st.one_of(st.sampled_from(good), PATHS) if good else PATHS)


def small_ints(low: int = 1, high: int = 4) -> st.SearchStrategy[str]:
    return st.integers(low, high).map(str)


def vectors(valid: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    """A comma-separated vector option's text: `valid`, or numbers of any count, at or past a
    bound, NaN, or not numbers at all."""
    return st.one_of(valid, st.lists(number_texts(st.floats(-0.1, 1.1).map(repr)), max_size=8).map(",".join),
                     st.sampled_from(["", ",", "0.5,,0.5", "0.5;0.5", "[0.5]", " ", "-0.5,1.5,0", "1e400,0,0"]))


# --- generated command lines ---------------------------------------------------------------

@dataclass(frozen=True)
class Command:
    """A generated command line: `{run}` and `{tmp}` stand for a copy of a run and a scratch folder."""

    argv: tuple[str, ...]
    names: tuple[str, ...]
    """What a refusal must name (an option, a field, a file): any one of them."""
    files: tuple[tuple[str, bytes], ...] = ()
    """Files to write first (paths with `{run}` or `{tmp}`)."""


def option(flag: str, values: st.SearchStrategy[list[str]], *names: str) -> st.SearchStrategy[tuple]:
    """`flag V...` (or `flag=V`, for one value), with what an error about it must name: the flag,
    `names` or a value (one that is more than a number)."""
    def forms(vs: list[str]) -> st.SearchStrategy[tuple]:
        shown = tuple(v for v in vs if len(v) > 1 and not v.isdigit())
        argvs = [[flag, *vs]] + ([[f"{flag}={vs[0]}"]] if len(vs) == 1 else [])
        return st.sampled_from(argvs).map(lambda argv: (argv, (flag, *names, *shown)))
    return values.flatmap(forms)


def positional(real: str, *names: str) -> st.SearchStrategy[tuple]:
    """A positional argument: mostly `real`, else one of PATHS (then an error must name it or `names`)."""
    return st.one_of(st.just(([real], ())), PATHS.map(lambda p: ([p], (p, *names))))


def commands(base: list[str], options: list[st.SearchStrategy[tuple]], first: st.SearchStrategy[tuple] | None = None,
             then: list[str] = (), most: int = 3) -> st.SearchStrategy[Command]:
    """`base`, the positional argument `first`, the fixed arguments `then` (valid ones), and one
    to `most` of the generated `options`."""
    def build(chosen: list[tuple]) -> Command:
        argv = (*base, *chosen[0][0], *then, *(a for argv, _ in chosen[1:] for a in argv))
        return Command(argv, tuple(n for _, names in chosen for n in names))
    head = first if first is not None else st.just(([], ()))
    return st.tuples(head, st.lists(st.one_of(options), min_size=1, max_size=most)).map(
        lambda t: build([t[0], *t[1]]))


# --- running them --------------------------------------------------------------------------

@dataclass
class Outcome:
    code: int
    message: str
    """The error shown: SystemExit's text (status 1) or argparse's usage and error (status 2)."""
    output: str = field(repr=False)
    """Everything written to stdout and stderr."""


def _terminal(errors: str) -> io.TextIOWrapper:
    return io.TextIOWrapper(io.BytesIO(), encoding="utf-8", errors=errors, write_through=True)


def _read(stream: io.TextIOWrapper) -> str:
    return stream.buffer.getvalue().decode("utf-8", "replace")


def run_cli(argv: list[str]) -> Outcome:
    """`main(argv)` in-process, its stdout a UTF-8 terminal's (strict: an undecodable file name
    printed there fails as it would) and its stderr Python's (backslashreplace)."""
    out, err = _terminal("strict"), _terminal("backslashreplace")
    code, message = 0, ""
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main(argv)
        except SystemExit as e:
            code, message = (1, e.code) if isinstance(e.code, str) else (e.code or 0, _read(err))
        except Accepted:
            pass
    return Outcome(code, message, _read(out) + _read(err))


def assert_clear(outcome: Outcome, names: tuple[str, ...]) -> None:
    """It worked, or it was refused with one paragraph that names one of `names`; no traceback."""
    assert "Traceback" not in outcome.output, outcome.output
    if outcome.code == 0:
        return
    message = outcome.message
    if outcome.code == 2:  # argparse's usage and error, or tyro's box of a config option's error
        assert ("usage: mocha-torch" in message and ": error: " in message
                or "╭" in message and "mocha-torch " in message and "--help" in message), message
    else:
        assert outcome.code == 1 and message.startswith("error: ") and "\n" not in message, outcome
    assert any(n.lower() in message.lower() for n in names), f"the error names none of {names}: {message}"


def assert_clear_exception(error: BaseException, names: tuple[str, ...]) -> None:
    """A Python API refusal: a ValueError or TypeError of one paragraph naming one of `names`."""
    assert isinstance(error, (ValueError, TypeError)), f"{type(error).__name__}: {error}"
    message = str(error)
    assert message and "\n\n" not in message and "Traceback" not in message, message
    assert any(n.lower() in message.lower() for n in names), f"the error names none of {names}: {message}"


@contextlib.contextmanager
def scratch(run_dir: Path | None = None):
    """A scratch folder with SCRATCH_FILES, the working directory meanwhile, holding a copy of
    `run_dir` as `run`; yields it and a MonkeyPatch undone at the end."""
    with tempfile.TemporaryDirectory() as tmp, pytest.MonkeyPatch.context() as patch:
        tmp = Path(tmp)
        for name, content in SCRATCH_FILES.items():
            (tmp / name).write_bytes(content)
        if run_dir is not None:
            shutil.copytree(run_dir, tmp / "run")
        patch.chdir(tmp)
        yield tmp, patch


def run_command(command: Command, tmp: Path) -> Outcome:
    """Write `command`'s files and run it in `tmp` (from `scratch`); it must work or be refused
    clearly, and a refused command must leave every file of the run as it was."""
    def expand(text: str) -> str:
        return text.replace("{run}", str(tmp / "run")).replace("{tmp}", str(tmp))

    for name, content in command.files:
        path = Path(expand(name))
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(content)
    run = tmp / "run"
    before = snapshot(run) if run.is_dir() else {}
    outcome = run_cli([expand(a) for a in command.argv])
    event(f"exit {outcome.code}")  # the statistics (--hypothesis-show-statistics) count each status
    assert_clear(outcome, tuple(expand(n) for n in command.names if n))
    if outcome.code != 0:
        assert (snapshot(run) if run.is_dir() else {}) == before, "a refused command changed the run's files"
    return outcome
