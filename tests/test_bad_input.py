"""Bad input (scenario and config files, command-line arguments, option values, damaged
results) is always one line naming the field, the value and what is allowed: exit 2, no
traceback, nothing written."""

from __future__ import annotations

import json
import string
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.helpers import ROOT
from tests.helpers.cli import one_line, run_cli
from workbench.sim.scenario import builtin_scenario
from workbench.study.compare_config import TOP_KEYS

# --- option types: one rule -----------------------------------------------------------------------


def test_text_option_in_a_compare_config_is_an_error_naming_the_field(tmp_path: Path) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text('[controllers.enkf_tde]\nestimator_options = { n_ensemble = "2" }\n')
    out = tmp_path / "r"
    rc, _, err = run_cli(["compare", "--config", str(cfg), "--out", str(out), "--only", "fig4"])
    assert rc == 2 and "n_ensemble" in one_line(err)
    assert not out.exists()


def test_unicode_digits_are_not_numbers_on_the_command_line(short_toml: Path) -> None:
    argv = ["run", "--scenario", str(short_toml), "--controller", "enkf_tde"]
    rc, _, err = run_cli([*argv, "--controller-opt", "estimator.n_ensemble=\u0663"])
    assert rc == 2 and "n_ensemble" in one_line(err)
    rc, out, err = run_cli([*argv, "--controller-opt", "estimator.n_ensemble=50"])
    assert rc == 0, err
    assert "n_ensemble" not in err and ": ok" in out


@pytest.mark.parametrize(
    ("controller", "key", "value"), [("enkf_tde", "n_ensemble", "5_0"), ("mpc", "rc", "1_0.5")]
)
def test_digit_separators_are_not_numbers_on_the_command_line(
    short_toml: Path, controller: str, key: str, value: str
) -> None:
    """Python's int('5_0') is 50 and float('1_0.5') 10.5, both in range: still refused."""
    argv = ["run", "--scenario", str(short_toml), "--controller", controller]
    rc, out, err = run_cli([*argv, "--controller-opt", f"{key}={value}"])
    assert rc == 2 and key.split(".")[-1] in one_line(err) and out == ""


def test_a_controller_option_given_twice_is_refused_naming_both_values(short_toml: Path) -> None:
    argv = ["run", "--scenario", str(short_toml), "--controller", "enkf_tde"]
    opts = ["--controller-opt", "n_ensemble=40", "--controller-opt", "n_ensemble=50"]
    rc, out, err = run_cli([*argv, *opts])
    line = one_line(err)
    assert rc == 2 and out == "" and "n_ensemble" in line and "40" in line and "50" in line


# --- scenarios ------------------------------------------------------------------------------------


@pytest.mark.parametrize("text", ["", "   ", "."])
def test_empty_or_directory_scenario_is_one_line(text: str) -> None:
    rc, _, err = run_cli(["run", "--scenario", text, "--controller", "tdc"])
    assert rc == 2 and "--scenario" in one_line(err)


# --- CLI ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf"])
def test_run_step_budget_must_be_a_positive_number(value: str, short_toml: Path) -> None:
    argv = ["run", "--scenario", str(short_toml), "--controller", "tdc"]
    rc, out, err = run_cli([*argv, "--step-budget-ms", value])
    assert rc == 2 and "--step-budget-ms" in one_line(err) and out == ""


def test_unusable_out_is_rejected_before_any_simulation(tmp_path: Path, short_toml: Path) -> None:
    a_file = tmp_path / "file"
    a_file.write_text("x")
    unwritable = "/proc/no-such-report"  # not writable even for a privileged user
    for out in ("", str(a_file), unwritable, str(a_file / "sub")):
        rc, stdout, err = run_cli(["compare", "--quick", "--only", "fig4", "--out", out])
        assert rc == 2 and "--out" in one_line(err), (out, err)
    for out in ("", str(tmp_path), "/proc/trace.npz", str(a_file / "t.npz")):
        argv = ["run", "--scenario", str(short_toml), "--controller", "tdc", "--out", out]
        rc, stdout, err = run_cli(argv)
        assert rc == 2 and "--out" in one_line(err) and stdout == "", (out, err)


def test_a_study_out_that_cannot_be_written_is_refused_before_any_run(tmp_path: Path) -> None:
    study = tmp_path / "s.toml"
    study.write_text(
        'title = "t"\nseeds = 1\n[[scenario]]\nlabel = "a"\nbase = "paper-case1"\n'
        'duration = 1.0\nsteady_start = 0.5\n[[controller]]\nlabel = "C"\nname = "tdc"\n'
    )
    a_file = tmp_path / "file"
    a_file.write_text("x")
    for out in (str(a_file), str(a_file / "sub"), "/proc/no-such-report"):
        rc, stdout, err = run_cli(["study", str(study), "--out", out, "--jobs", "1"])
        assert rc == 2 and "--out" in one_line(err) and stdout == "", (out, err)
    assert not (tmp_path / "s.report").exists()


@pytest.mark.parametrize("only", [",,", "", " ", "fig4,,nope"])
def test_only_empty_or_unknown_writes_nothing(tmp_path: Path, only: str) -> None:
    out = tmp_path / "r"
    (out / "data").mkdir(parents=True)
    runs = out / "data" / "runs.csv"
    runs.write_text("run_id\nprecious\n")
    rc, _, err = run_cli(["compare", "--quick", "--seeds", "1", "--only", only, "--out", str(out)])
    assert rc == 2 and "--only" in one_line(err)
    assert runs.read_text() == "run_id\nprecious\n"
    assert sorted(p.name for p in out.rglob("*")) == ["data", "runs.csv"]


def test_command_line_options_are_validated_even_when_unused(tmp_path: Path) -> None:
    base = ["compare", "--quick", "--seeds", "1", "--only", "fig4", "--out", str(tmp_path / "r")]
    rc, _, err = run_cli([*base, "--mpc-backend", "no-such-backend"])
    assert rc == 2 and "no-such-backend" in one_line(err)
    rc, _, err = run_cli([*base, "--controller-opt", "n_ensemble=50"])
    assert rc == 2 and "--controller" in one_line(err)
    assert not (tmp_path / "r").exists()


def test_report_on_damaged_data_is_one_line(tmp_path: Path) -> None:
    data = tmp_path / "r" / "data"
    data.mkdir(parents=True)
    (data / "runs.csv").write_text("run_id,seed\na,0\n")
    for manifest in ('{"experiments": [', '{"experiments": 3}', "\xff"):
        (data / "manifest.json").write_text(manifest, encoding="latin-1")
        rc, _, err = run_cli(["report", "--out", str(tmp_path / "r")])
        assert rc == 2 and "manifest.json" in one_line(err), manifest
    (data / "manifest.json").write_text('{"experiments": [], "settings": {"runs": 5}}')
    rc, _, err = run_cli(["report", "--out", str(tmp_path / "r")])
    assert rc == 2 and "runs.csv" in one_line(err) and "5" in err
    (data / "runs.csv").write_text('garbage,"\n')
    rc, _, err = run_cli(["report", "--out", str(tmp_path / "r")])
    assert rc == 2 and "runs.csv" in one_line(err)


def test_run_into_a_closed_pipe_ends_quietly(short_toml: Path) -> None:
    cmd = [sys.executable, "-m", "workbench", "run", "--scenario", str(short_toml)]
    proc = subprocess.Popen(
        [*cmd, "--controller", "tdc"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    proc.stdout.close()  # like `| head -0`: the reader is gone before the first line
    err = proc.stderr.read().decode()
    proc.wait(timeout=60)
    assert "BrokenPipeError" not in err and "Traceback" not in err and "Exception" not in err, err


# --- bad input: always one line naming the field, exit 2 ------------------------------------------

WORDS = st.text(alphabet=string.ascii_letters + string.digits + "_-. <>&'", min_size=1, max_size=12)
NOT_NUMBER = st.one_of(WORDS, st.booleans(), st.lists(st.integers(), max_size=2))
NEG = st.floats(max_value=-1e-3, min_value=-1e12)
HUGE = st.floats(min_value=1e10, max_value=1e300)


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, float):
        return repr(v) if v == v and abs(v) != float("inf") else ("nan" if v != v else "inf")
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return str(v)


def to_toml(data: dict, prefix: str = "") -> str:
    """A small TOML writer for the shapes these tests generate (tables nested to any depth)."""
    lines = [f"{k} = {toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            name = f"{prefix}{k}"
            lines.append(f"[{name}]")
            lines.append(to_toml(v, prefix=f"{name}."))
    return "\n".join(lines) + "\n"


# (field, a strategy of values that are certainly invalid for it)
BAD_TOP = {
    "T": st.one_of(NOT_NUMBER, NEG, HUGE, st.just(0.0), st.just(0.015)),
    "duration": st.one_of(NOT_NUMBER, NEG, HUGE),
    "steady_start": st.one_of(NOT_NUMBER, NEG, HUGE),
    "dt": st.one_of(NOT_NUMBER, NEG, HUGE),
    "psi_c": st.one_of(NOT_NUMBER, st.floats(min_value=1.6, max_value=1e6)),
    "seed": st.one_of(WORDS, st.booleans(), st.floats(allow_nan=False), st.integers(max_value=-1)),
    "added_mass_scale": st.one_of(NOT_NUMBER, NEG, HUGE),
    "drag_scale": st.one_of(NOT_NUMBER, NEG, HUGE),
    "current_sigma": st.one_of(NOT_NUMBER, NEG, HUGE),
    "divergence_bound": st.one_of(NOT_NUMBER, NEG, HUGE, st.just(0.0)),
    "tau_max": st.one_of(st.booleans(), NEG, st.just(0.0)),
    "kp": st.one_of(st.lists(st.floats(0, 10), max_size=2), st.lists(NEG, min_size=3, max_size=3)),
}
BAD_NESTED = {
    "noise.case": st.one_of(st.integers().filter(lambda i: i not in (1, 2, 3)), WORDS),
    "noise.mode": WORDS.filter(lambda s: s not in ("none", "velocity", "force")),
    "noise.q": st.one_of(
        st.lists(st.floats(0, 1), max_size=2), st.lists(NEG, min_size=3, max_size=3)
    ),
    "reference.kind": WORDS.filter(
        lambda s: s not in ("paper", "step", "ramp", "sine", "helix", "waypoints")
    ),
    "vehicle.m_u": NOT_NUMBER,
}


@st.composite
def bad_scenario(draw) -> tuple[dict, str]:
    data: dict = {"base": "paper-case1", "duration": 1.0, "steady_start": 0.5}
    kind = draw(st.sampled_from(["top", "nested", "unknown"]))
    if kind == "top":
        field = draw(st.sampled_from(sorted(BAD_TOP)))
        data[field] = draw(BAD_TOP[field])
        return data, field
    if kind == "nested":
        field = draw(st.sampled_from(sorted(BAD_NESTED)))
        table, key = field.split(".")
        data[table] = {key: draw(BAD_NESTED[field])}
        return data, field
    key = draw(st.text(alphabet=string.ascii_lowercase + "_", min_size=1, max_size=10))
    known = {"T", "duration", "steady_start", "dt", "psi_c", "seed", "name", "base", "kp", "kd"}
    if key in known or key in builtin_scenario("paper-case1").to_dict():
        key = key + "_zz"
    data[key] = 1
    return data, key


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(bad_scenario())
def test_bad_scenario_files_give_one_line_naming_the_field(case) -> None:
    data, field = case
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bad.toml"
        path.write_text(to_toml(data))
        rc, _, err = run_cli(["run", "--scenario", str(path), "--controller", "tdc"])
    assert rc == 2, (data, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert field.split(".")[-1] in err, (field, err)


BAD_CONFIG = {
    "seeds": st.one_of(
        st.integers(max_value=0), st.integers(min_value=100_001), WORDS, st.booleans()
    ),
    "jobs": st.one_of(st.integers(max_value=0), st.integers(min_value=257), WORDS, st.floats()),
    "quick": st.one_of(st.integers(), WORDS),
    "step_budget_ms": st.one_of(NEG, st.just(0.0), WORDS),
    "extra_controllers": st.one_of(WORDS, st.lists(st.integers(), min_size=1, max_size=2)),
}
BAD_OPTIONS = {  # [controllers.NAME] tables: (name, option) -> certainly invalid values
    ("enkf_tde", "estimator_options.n_ensemble"): st.one_of(st.integers(max_value=1), WORDS),
    ("tdc", "reading"): WORDS.filter(lambda s: s not in ("acceleration", "literal")),
    ("linear", "form"): WORDS.filter(lambda s: s not in ("pd", "mrb")),
    ("tdc", "no_such_option"): st.integers(),
    ("no_such_controller", "x"): st.integers(),
}


@st.composite
def bad_config(draw) -> tuple[dict, str]:
    data: dict = {"seeds": 1, "quick": True}
    if draw(st.booleans()):
        field = draw(st.sampled_from(sorted(BAD_CONFIG)))
        data[field] = draw(BAD_CONFIG[field])
        return data, field
    if draw(st.booleans()):
        key = draw(st.text(alphabet=string.ascii_lowercase, min_size=1, max_size=8))
        key = key if key not in TOP_KEYS else key + "zz"
        data[key] = 1
        return data, key
    name, opt = draw(st.sampled_from(sorted(BAD_OPTIONS)))
    value = draw(BAD_OPTIONS[(name, opt)])
    table, _, inner = opt.partition(".")  # estimator_options.KEY: a table of its own
    data["controllers"] = {name: {table: {inner: value}} if inner else {opt: value}}
    return data, name if name == "no_such_controller" else opt


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(bad_config())
def test_bad_compare_configs_give_one_line_naming_the_field(case) -> None:
    data, field = case
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "compare.toml"
        path.write_text(to_toml(data))
        rc, _, err = run_cli(["compare", "--config", str(path), "--out", tmp, "--only", "fig4"])
        assert not (Path(tmp) / "index.html").exists()
    assert rc == 2, (data, err)
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert field in err, (field, err)


def test_config_is_data_never_code(tmp_path) -> None:
    marker = tmp_path / "PWNED"
    path = tmp_path / "c.toml"
    path.write_text(f"seeds = \"__import__('os').system('touch {marker}')\"\n")
    rc, _, err = run_cli(["compare", "--config", str(path), "--out", str(tmp_path / "r")])
    assert rc == 2 and "seeds" in err
    assert not marker.exists()
    rc, _, err = run_cli(["compare", "--config", str(tmp_path / "missing.toml")])
    assert rc == 2 and "missing.toml" in err
    (tmp_path / "broken.toml").write_text("seeds = [\n")
    rc, _, err = run_cli(["compare", "--config", str(tmp_path / "broken.toml")])
    assert rc == 2 and "not valid TOML" in err and len(err.strip().splitlines()) == 1


def test_bad_cli_arguments_give_one_line(tmp_path) -> None:
    for argv, word in (
        (["compare", "--seeds", "0"], "--seeds"),
        (["compare", "--jobs", "0"], "--jobs"),
        (["compare", "--only", "table99"], "--only"),
        (["compare", "--step-budget-ms", "-1"], "--step-budget-ms"),
        (["compare", "--executor", "dask"], "--scheduler"),
        (["compare", "--controller", "nope"], "nope"),
        (["compare", "--controller", "tdc", "--controller-opt", "bogus=1"], "bogus"),
        (["report", "--out", str(tmp_path / "empty")], "--out"),
    ):
        rc, _, err = run_cli(
            [*argv, "--out", str(tmp_path / "r")] if argv[0] == "compare" else argv
        )
        assert rc == 2, (argv, err)
        assert len(err.strip().splitlines()) == 1 and word in err, (argv, err)


def test_an_executor_that_breaks_before_any_run_names_no_saved_directory() -> None:
    from workbench.cli.run_flags import interrupted_message
    from workbench.study.engine import RunsInterrupted

    text = interrupted_message(RunsInterrupted("no scheduler at tcp://x:1", 0), "/nowhere/data")
    assert "/nowhere" not in text and "nothing was saved" in text and "--resume" not in text
    text = interrupted_message(RunsInterrupted("worker lost", 3), "/r/data")
    assert "3 finished runs are saved in /r/data" in text and "--resume" in text


# --- every output path is checked before any work -----------------------------------------------


def _a_file(tmp_path: Path) -> Path:
    path = tmp_path / "a_file"
    path.write_text("x")
    return path


def test_plot_under_a_file_is_one_line(tmp_path: Path, short_toml: Path) -> None:
    trace = tmp_path / "t.npz"
    rc, _, err = run_cli(
        ["run", "--scenario", str(short_toml), "--controller", "tdc", "--out", str(trace)]
    )
    assert rc == 0, err
    target = _a_file(tmp_path) / "x.svg"
    rc, out, err = run_cli(["plot", str(trace), "-o", str(target)])
    assert rc == 2 and "-o=" in one_line(err) and "is not a directory" in err and out == ""


@pytest.mark.parametrize(
    "argv",
    [
        ["docs", "--out", "{f}/reference.md"],
        ["new-controller", "my_law", "--out", "{f}/my_law.py"],
        ["bench", "--quick", "--sections", "plant", "--out", "{f}/bench.json"],
    ],
    ids=["docs", "new-controller", "bench"],
)
def test_an_output_file_under_a_file_is_refused_before_any_work(tmp_path: Path, argv) -> None:
    f = _a_file(tmp_path)
    rc, out, err = run_cli([a.format(f=f) for a in argv])
    assert rc == 2 and "--out=" in one_line(err) and "is not a directory" in err
    assert out == ""  # the benchmark did not run


def test_a_very_long_controller_name_is_one_line(tmp_path: Path) -> None:
    rc, out, err = run_cli(["new-controller", "a" * 300, "--out", str(tmp_path / "x.py")])
    assert rc == 2 and "allowed 1..64 characters" in one_line(err)
    assert not (tmp_path / "x.py").exists()


def test_a_directory_given_as_the_study_file_is_one_line(tmp_path: Path) -> None:
    rc, _, err = run_cli(["study", str(tmp_path)])
    assert rc == 2 and "is a directory" in one_line(err)
