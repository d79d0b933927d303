"""The resume cache keys each run on the workbench's code and on its own controller's source:
editing one plug-in reruns its cells only (workbench.study.controller_version)."""

from __future__ import annotations

import shutil
from pathlib import Path

from workbench.sim.registry import ControllerSpec
from workbench.study.controller_version import CodeVersion, local_sources, spec_version

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _study(tmp: Path) -> Path:
    shutil.copy(EXAMPLES / "sliding_mode.py", tmp / "sliding_mode.py")
    path = tmp / "plugin.toml"
    path.write_text(
        'title = "A plug-in beside TDC"\nseeds = 2\n\n'
        '[[scenario]]\nlabel = "case 1"\nbase = "paper-case1"\nduration = 1.0\n'
        "steady_start = 0.5\n\n"
        '[[controller]]\nlabel = "TDC"\nname = "tdc"\n\n'
        '[[controller]]\nlabel = "SMC"\nname = "sliding_mode.py:SlidingMode"\n'
    )
    return path


def _run(path: Path, out: Path, resume: bool):
    from workbench.study.api import execute_study
    from workbench.study.settings import run_settings
    from workbench.study.studyfile import MAX_SEEDS

    settings = run_settings(out=out, seeds_max=MAX_SEEDS, jobs=1, timing_reps=None, resume=resume)
    return execute_study(path, settings).outcome


def test_editing_one_plugin_reruns_only_its_rows(tmp_path: Path) -> None:
    path, out = _study(tmp_path), tmp_path / "out"
    first = _run(path, out, resume=False)
    # every study also runs the built-in zero_force as its hidden reference: reused like tdc
    hidden = {t.run_id for t in first.tasks if t.spec.name == "zero_force"}
    runs = {t.run_id: t.spec.name for t in first.tasks if t.run_id not in hidden}
    assert sorted(runs.values()) == ["sliding_mode", "sliding_mode", "tdc", "tdc"] and hidden
    again = _run(path, out, resume=True)
    assert again.reused == 4 + len(hidden)
    assert {t.run_id for t in again.tasks} == set(runs) | hidden

    plugin = tmp_path / "sliding_mode.py"
    plugin.write_text(plugin.read_text() + "\n# an edit that changes no number\n")
    edited = _run(path, out, resume=True)
    assert edited.reused == 2 + len(hidden)  # the TDC runs and the hidden reference's
    assert hidden <= {t.run_id for t in edited.tasks}
    kept = {t.run_id for t in edited.tasks} & set(runs)
    assert {runs[r] for r in kept} == {"tdc"} and len(kept) == 2
    rows = [edited.rows[t.run_id] for t in edited.tasks]
    assert {r["status"] for r in rows} == {"ok"}
    # the rows of the edited plug-in are new runs with the same numbers (the edit was a comment)
    for t in edited.tasks:
        if t.spec.name == "sliding_mode":
            old = next(r for r, name in runs.items() if name == "sliding_mode" and
                       first.rows[r]["seed"] == t.seed)  # fmt: skip
            assert edited.rows[t.run_id]["rms_whole_x"] == first.rows[old]["rms_whole_x"]


def test_a_plugins_key_covers_the_modules_beside_it_that_it_imports(tmp_path: Path) -> None:
    (tmp_path / "gains.py").write_text("KP = 1.0\n")
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "__init__.py").write_text("")
    (tmp_path / "pkg" / "law.py").write_text("from . import tables\n")
    (tmp_path / "pkg" / "tables.py").write_text("T = 2\n")
    (tmp_path / "unused.py").write_text("X = 3\n")
    main = tmp_path / "ctrl.py"
    main.write_text("import numpy as np\nimport gains\nfrom pkg.law import x\n")
    names = [p.relative_to(tmp_path).as_posix() for p in local_sources(main)]
    assert names == ["ctrl.py", "gains.py", "pkg/__init__.py", "pkg/law.py", "pkg/tables.py"]


def test_built_in_runs_keep_the_workbench_version() -> None:
    version = CodeVersion("abc", {"sliding_mode": "1234"})
    assert spec_version(version, ControllerSpec("tdc")) == "abc"
    assert spec_version(version, ControllerSpec("sliding_mode")) == "abc+sliding_mode:1234"
    assert spec_version("abc", ControllerSpec("sliding_mode")) == "abc"
    import pickle

    again = pickle.loads(pickle.dumps(version))
    assert again == "abc" and again.controllers == {"sliding_mode": "1234"}


def test_editing_one_plugin_reruns_only_its_trials_in_a_search(tmp_path: Path) -> None:
    """A search's trials are runs too: their keys are per controller, like a study's."""
    import workbench
    from tests.helpers.search_cases import HELPERS, tune_study

    space = {"a": {"low": 0.0, "high": 1.0}, "b": {"low": 0.0, "high": 1.0}}
    for name in ("first", "second"):  # two plug-ins of one law, each named for its file
        text = HELPERS.read_text().replace('name = "shifted_pd"', f'name = "shifted_{name}"')
        (tmp_path / f"{name}.py").write_text(text)
    study = tune_study(2, heldout_seeds=[10], space={"first": space, "second": space})
    study["seeds"] = 1
    study["scenario"][0] = {**study["scenario"][0], "duration": 2.0, "steady_start": 1.0}
    study["controller"] = [
        {"label": name, "name": f"{tmp_path / name}.py:ShiftedPD"} for name in ("first", "second")
    ]
    out = tmp_path / "out"
    first = workbench.run_search(study, out=out)
    before = workbench.load_results(out)
    (tmp_path / "second.py").write_text((tmp_path / "second.py").read_text() + "\n# edited\n")
    again = workbench.run_search(study, out=out, resume=True)
    after = workbench.load_results(out)
    ids = {label: set(before.loc[before["controller"] == label, "run_id"]) for label in ("first",)}
    kept = set(after["run_id"]) & set(before["run_id"])
    assert ids["first"] <= kept  # the unchanged plug-in's runs are reused
    second_before = set(before.loc[before["controller"] == "second", "run_id"])
    assert second_before and not second_before & set(
        after.loc[after["controller"] == "second", "run_id"]
    )
    assert again.study.meta["reused"] == len(ids["first"]) > 0
    assert first.study.meta["reused"] == 0
