"""A search (renderer kind "search"): its setup, the objective's history (best so far against
trials), each parameter's importance, then for a tune the best points, their held-out
confirmation against the defaults and the verdict between the tuned controllers, and for a
stress the worst case found (its point, seed, value against the bound, trace and a scenario
file that reproduces it). Every trial is in the trials table and its runs in data/runs.csv
(columns search, trial, phase)."""

from __future__ import annotations

from typing import Any

from workbench.report import figures, search_tables
from workbench.report.blocks import Block, Section, Writer, bullet_list, ci, fmt, para, pre, section
from workbench.report.search_figures import fig_history
from workbench.report.search_verdict import stress_verdict, tune_verdict
from workbench.report.tables import Results
from workbench.study.search.space import describe


def render(res: Results, w: Writer, study: dict[str, Any]) -> list[Section]:
    meta = study["meta"]
    answer = (
        tune_verdict(res, w, study)
        if meta.get("use") == "tune"
        else stress_verdict(study)
        if meta.get("use") == "stress"
        else []
    )
    sections = [
        *([section("search_verdict", "Verdict", answer)] if answer else []),
        section("search_setup", "Setup", _setup(study)),
        section("search_history", "Search", _history(w, meta)),
    ]
    if meta.get("use") == "tune":
        title = "Tuned on training seeds, confirmed on held-out seeds"
        sections.append(section("search_tune", title, _tune(res, w, study)))
    elif meta.get("use") == "stress":
        sections.append(section("search_stress", "Worst case", _stress(res, w, meta)))
    return sections


def _setup(study: dict[str, Any]) -> list[Block]:
    meta = study["meta"]
    s = meta["search"]
    blocks: list[Block] = []  # the title and the description are the page's header
    items = [
        f"study file: {meta['file']}; use: {s['use']}"
        + (
            "; QUICK mode: runs shortened to a tenth, few trials (smoke test only)"
            if meta["quick"]
            else ""
        ),  # fmt: skip
        f"sampler: {s['sampler']}, seed {s['sampler_seed']} (same seed, same trials); "
        f"{s['trials']} trials per searched study, {s['per_round']} asked per round",
        f"objective: {s['objective']['label']}, {s['objective']['direction']}d; a run that "
        f"failed or diverged scores {fmt(meta.get('penalty'))} (the scenario's divergence bound)",
        f"training seeds: {_seeds(meta['seeds'])}",
    ]
    if meta["heldout_seeds"]:
        items.append(f"held-out seeds: {_seeds(meta['heldout_seeds'])} (none is a training seed)")
    if s.get("bound") is not None:
        items.append(f"bound: the objective at most {fmt(s['bound'])}")
    for label, params in s["spaces"].items():
        items.append(f"space of {label}: " + "; ".join(_param(p) for p in params))
    items.append(
        f"runs: {meta['simulated']} simulated, {meta['reused']} reused from the results "
        f"database; {fmt(meta['run_s'], 3)} s running trials and confirmations, "
        f"{fmt(meta.get('search_s'), 3)} s in the sampler and its storage, "
        f"{fmt(meta['wall_s'], 3)} s in all (wall clock, this run)"
    )
    blocks.append(bullet_list(items))
    return blocks


def _param(p: dict[str, Any]) -> str:
    if "choices" in p:
        return f"{p['name']} in {p['choices']}"
    scale = "log" if p["log"] else "linear"
    kind = "integers" if p["int"] else "numbers"
    return f"{p['name']} {fmt(p['low'])}..{fmt(p['high'])} ({scale}, {kind})"


def _seeds(seeds: list[int]) -> str:
    if seeds and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}..{seeds[-1]} ({len(seeds)})"
    return ", ".join(map(str, seeds))


def _history(w: Writer, meta: dict[str, Any]) -> list[Block]:
    label = meta["search"]["objective"]["label"]
    blocks: list[Block] = []
    title = f"Objective vs trial: {label}"
    blocks.append(w.figure("search_history", fig_history(meta["studies"], title, "value"), title))
    head, rows = ["search", "parameter", "importance"], []
    for s in meta["studies"]:
        for k, v in sorted((s["importance"] or {}).items(), key=lambda kv: -kv[1]):
            rows.append([s["name"], k, fmt(v, 3)])
    note = (
        "Importance: the squared Spearman rank correlation of a range parameter with the trial "
        "value (for a choice, the share of the values' rank variance between its choices), "
        "divided by their sum. It finds parameters that move the value one way; an optimum "
        "inside a range scores low (workbench.study.search.importance)."
    )
    blocks.append(para(note))
    if rows:
        table = search_tables.pd.DataFrame(rows, columns=head)
        blocks.append(w.table("search_importance", "Parameter importance", head, rows, table))
    trials = search_tables.trials_table(meta)
    if not trials.empty:
        head = list(trials.columns)
        rows = [[fmt(v) for v in r] for r in trials.itertuples(index=False)]
        blocks.append(w.table("search_trials", "Every trial", head, rows, trials))
    return blocks


def _tune(res: Results, w: Writer, study: dict[str, Any]) -> list[Block]:
    meta = study["meta"]
    table = search_tables.heldout_table(res, study)
    blocks: list[Block] = [
        para(
            "Each controller was searched over its own options with the same number of trials "
            "on the training seeds; its best point then ran on the held-out seeds, beside its "
            "default options. Per held-out seed (the same noise for both): difference = tuned "
            "- default (mean, 95% t-interval) and ratio = tuned / default (geometric mean, "
            "95% interval on the log scale); the seeds where the tuned point did better, and "
            "the paired t-test's p-value."
        )
    ]
    if not table.empty:
        head = [
            "controller",
            "best trial",
            "best point",
            "training: best",
            "training: default",
            "held-out: tuned",
            "held-out: default",
            "tuned - default [95% CI]",
            "tuned / default [95% CI]",
            "seeds tuned better",
            "p",
        ]
        rows = [
            [
                r.controller,
                fmt(r.best_trial),
                describe(r.best_point) or "-",
                fmt(r.train_best),
                fmt(r.train_default),
                fmt(r.heldout_tuned),
                fmt(r.heldout_default),
                ci(r.diff_mean, r.diff_lo, r.diff_hi),
                ci(r.ratio, r.ratio_lo, r.ratio_hi),
                f"{r.tuned_better}/{r.pairs}",
                fmt(r.p_value, 2),
            ]  # fmt: skip
            for r in table.itertuples(index=False)
        ]
        blocks.append(w.table("search_heldout", "Best points and their confirmation", head,
                              rows, table))  # fmt: skip
    verdict = search_tables.verdict_table(res, study)
    if len(verdict) > 1:
        best = verdict.iloc[0]
        blocks.append(
            para(
                f"Verdict on the held-out seeds: {best['controller']} tuned has the lowest "
                f"{meta['search']['objective']['label']} ({fmt(best['heldout'])}). Each other "
                "tuned controller paired with it (other - best per seed, 95% CI): an interval "
                "above 0 is a difference beyond the seeds' luck."
            )
        )
        head = ["controller (tuned)", "held-out value", "minus the best [95% CI]",
                "over the best [95% CI]", "pairs", "p"]  # fmt: skip
        rows = [
            [
                r.controller,
                fmt(r.heldout),
                ci(r.vs_best_mean, r.vs_best_lo, r.vs_best_hi),
                ci(r.vs_best_ratio, r.vs_best_ratio_lo, r.vs_best_ratio_hi),
                fmt(r.pairs),
                fmt(r.p_value, 2),
            ]  # fmt: skip
            for r in verdict.itertuples(index=False)
        ]
        blocks.append(w.table("search_verdict", "Tuned controllers, held-out", head, rows,
                              verdict))  # fmt: skip
    panels = []
    for c in meta.get("controllers", []):
        lines = []
        for phase, name in (("heldout-tuned", "tuned"), ("heldout-default", "default")):
            rec = c.get(phase)
            if rec and rec["run_ids"]:
                lines.append((name, _trace(res, rec["run_ids"][0])))
        panels.append((c["controller"], lines))
    if panels:
        seed = meta["heldout_seeds"][0] if meta["heldout_seeds"] else "-"
        title = f"Tracking error vs time, held-out seed {seed}"
        blocks.append(w.figure("search_errors", figures.fig_errors(panels, title), title))
    return blocks


def _trace(res: Results, rid: str) -> dict[str, Any] | None:
    return None if res.store is None else res.store.load_trace(rid)


def _stress(res: Results, w: Writer, meta: dict[str, Any]) -> list[Block]:
    worst = meta.get("worst")
    if worst is None:
        return [para("No trial finished: no worst case.")]
    bound = meta.get("bound")
    value = meta["worst_value"]
    verdict = (
        "no bound was given"
        if bound is None
        else f"the bound {fmt(bound)} is FALSIFIED here"
        if meta["falsified"]
        else f"within the bound {fmt(bound)}: no trial falsified it"
    )
    blocks: list[Block] = [
        para(
            f"{meta['controller']}: the largest {meta['search']['objective']['label']} found is "
            f"{fmt(meta['worst']['trial_value'])} (trial {worst['trial']}), at "
            f"{describe(worst['point'])}. Its worst seed, {worst['seed']}, scores {fmt(value)} "
            f"(run status {meta['status']}): {verdict}."
        ),
        para(
            f"The scenario file {meta['scenario_file']} (below) reproduces it: "
            f"`python -m workbench run --scenario {meta['scenario_file']} --controller "
            f"{meta.get('controller_name', meta['controller'])}` runs that point on its seed "
            f"(the file's `seed`), with the controller's options "
            f"{meta.get('controller_options') or 'at their defaults'}."
        ),
        pre(meta["scenario_toml"]),
    ]
    trace = _trace(res, worst["run_ids"][0]) if worst["run_ids"] else None
    title = f"Worst case: {describe(worst['point'])}, seed {worst['seed']}"
    fig = figures.fig_errors([(meta["controller"], [("worst case", trace)])], title)
    blocks.append(w.figure("search_worst", fig, title))
    return blocks
