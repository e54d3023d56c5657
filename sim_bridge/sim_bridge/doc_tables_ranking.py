"""The doc_tables renderers of the grasp-choice studies (issue 11): what the posterior's candidates hold, the
approach-aware ranking per lambda, and candidate weights against the shipped ones. Registered in
:data:`sim_bridge.doc_tables.BLOCKS`."""

from __future__ import annotations

__all__ = ["candidate_coverage", "candidate_picks", "consistency_training", "hidden_side", "occupancy_gate",
           "segmentation", "approach_ranking", "weight_candidates", "paired_rounds", "ci_text", "opt_percent",
           "view_outcomes", "confidence_curve"]


def ci_text(value: float, ci: list[float], scale: float = 1.0) -> str:
    """A rate and its interval as "v [lo, hi]" (scaled, one decimal)."""
    return f"{scale * value:.1f} [{scale * ci[0]:.1f}, {scale * ci[1]:.1f}]"


def opt_percent(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.0f} %"


COVERAGE_ROWS = {"top_1": "at least one of the first 1 ranked candidates succeeds",
                 "top_5": "... of the first 5", "top_10": "... of the first 10", "all": "... of all (and the MAP)"}


def candidate_coverage(result: dict) -> list[str]:
    """What the posterior's candidates hold against what each choice executes (candidate_coverage.json)."""
    s = result["summary"]
    lines = [f"Measured {s['date']} on {s['machine']}: {s['scenes']} packed development scenes (seeds "
             f"{s['scene_seeds'][0]}-{s['scene_seeds'][1]}), the MAP and up to {s['candidates_per_scene']} ranked "
             "candidates each, every one executed free-hand from the same snapshot "
             "(`docs/benchmarks/candidate_coverage.json`).", "",
             "| the posterior's candidates: scenes where ... | % |", "|---|---|"]
    lines += [f"| {COVERAGE_ROWS[k]} | {ci_text(r['success_rate'], r['ci95'], 100.0)} |"
              for k, r in s["coverage"].items()]
    lines += ["", "| first grasp executed | success % |", "|---|---|"]
    lines += [f"| {name.replace('_', ' ')} | {ci_text(r['success_rate'], r['ci95'], 100.0)} |"
              for name, r in s["choices"].items()]
    p = s["predictors"]
    flags = [("the observed-cloud check", p["cloud_check"])] + [
        (f"occupancy > {k.rsplit('_', 1)[1]}", v) for k, v in p.items() if k.startswith("occupancy_above_")]
    lines += ["", f"Over all {p['candidates']} candidates ({opt_percent(p['collision_fraction'])} collide on the approach):",
              "", "| flag | candidates flagged | P(collision \\| flagged) | P(collision \\| not) |", "|---|---|---|---|"]
    lines += [f"| {name} | {opt_percent(v['flagged_fraction'])} | {opt_percent(v['p_collision_if_flagged'])} | "
              f"{opt_percent(v['p_collision_if_not'])} |" for name, v in flags]
    lines += ["", f"AUC of the log posterior for success: {p['log_posterior_auc_for_success']:.3f}; of the swept "
              f"occupancy for a collision: {p['occupancy_auc_for_collision']:.3f}."]
    for name, part in s.get("slices", {}).items():
        c = part["choices"]
        lines += ["", f"Seeds {name} ({part['scenes']} scenes): the MAP {100 * c['map']['success_rate']:.1f} %, "
                     + ", ".join(f"{k.replace('_', ' ')} {100 * v['success_rate']:.1f} %" for k, v in c.items()
                                 if k.startswith("best_log_posterior_minus")) + "."]
    return lines


def approach_ranking(result: dict) -> list[str]:
    """First-grasp success of the paper's MAP and of the approach-aware ranking per lambda (approach_ranking.json)."""
    first, last = result["scene_seeds"]
    lines = [f"Measured {result['date']} on {result['machine']}: {last - first + 1} packed development scenes (seeds "
             f"{first}-{last}), one grasp each, free hand (`docs/benchmarks/approach_ranking.json`; 95 % Wilson "
             "intervals; the sign test is paired on the scenes).", "",
             "| first grasp of | success % | scenes only it succeeds on / only `full` | sign test p |",
             "|---|---|---|---|"]
    for name, r in result["rows"].items():
        label = "`full` (the MAP, the paper's ranking)" if name == "full" else \
            f"the first ranked, lambda = {r['approach_weight']:g}" + \
            (" (map_only: the MAP and the prior samples)" if r.get("map_only") else "") + \
            (f" with {r['num_samples']} posterior samples ({r['posterior_chains']} chains)" if "num_samples" in r
             else "")
        pair = "-" if name == "full" else f"{r['only_this_succeeds']} / {r['only_full_succeeds']}"
        p = "-" if name == "full" else f"{r['sign_test_p']:.1g}"
        lines.append(f"| {label} | {ci_text(r['success_rate'], r['ci95'], 100.0)} | {pair} | {p} |")
    full = result["rows"]["full"]
    failures = {k: v for k, v in full["outcomes"].items() if k != "success"}
    lines += ["", "The failures of `full`'s first grasp: " + ", ".join(
        f"{v} {k.replace('_', ' ')}" for k, v in sorted(failures.items(), key=lambda kv: -kv[1])) + ".",
        "What the hand met first on those collisions (the replayed approach's contacts; the target is the object "
        "nearest the grasp point): " + ", ".join(f"{k} {v}" for k, v in full.get("approach_contacts", {}).items())
        + ".", "",
        f"When this was measured, infer_node served lambda = {result['serving_approach_weight']:g} "
        "(`PlanConfig.approach_weight`, the `approach_weight` parameter)."]
    return lines


def _metric(x: float | None) -> str:
    return "-" if x is None else f"{x:.3f}"


def weight_candidates(result: dict) -> list[str]:
    """Candidate weights paired with the shipped ones on the same development scenes (weight_candidates.json)."""
    first, last = result["scene_seeds"]
    ref = result["reference"]
    label = ref.get("label", "shipped")  # JSON from before the label: the reference was the shipped weights
    objects = result.get("objects_per_scene")  # JSON from before the key: 5-object scenes, as the benchmark
    of = "" if objects in (None, 5) else f" of {objects} object{'s' if objects != 1 else ''}"
    lines = [f"Measured {result['date']} on {result['machine']}: the first grasp on {last - first + 1} packed "
             f"development scenes{of} (seeds {first}-{last}), each candidate paired with the reference ({label}) on the "
             "same scenes (the sign test is exact and two-sided).", "",
             "| weights | test AUC | occupancy IoU | `full` first grasp % | only it / only reference | p "
             "| ranking at lambda = 100 % | only it / only reference | p |", "|---|---|---|---|---|---|---|---|---|"]
    ref_fg = result["rows"][0]["first_grasp"] if result["rows"] else {}
    ref_cells = [f"{100 * ref_fg[n]['reference_success_rate']:.1f} | - | -" if n in ref_fg else "- | - | -"
                 for n in ("full", "lambda_100")]
    lines.append(f"| {label} | {_metric(ref['test_auc'])} | {_metric(ref['occupancy_iou_uniform'])} | "
                 + " | ".join(ref_cells) + " |")
    for row in result["rows"]:
        cells = []
        for name in ("full", "lambda_100"):
            r = row["first_grasp"].get(name)
            cells.append("- | - | -" if r is None else f"{ci_text(r['success_rate'], r['ci95'], 100.0)} | "
                         f"{r['only_this_succeeds']} / {r['only_full_succeeds']} | {r['sign_test_p']:.2g}")
        lines.append(f"| {row['candidate']} | {_metric(row['test_auc'])} | {_metric(row['occupancy_iou_uniform'])} | "
                     + " | ".join(cells) + " |")
    return lines


CALIBRATION_GROUPS = {"map_and_samples": "MAP and gHMC samples", "informed": "informed proposal (privileged)",
                      "near_surface": "near-surface proposal", "uniform": "uniform proposal"}
POOLS = {"map_and_samples": "the MAP and gHMC samples", "mix": "the proposal mix", "all": "all of them"}


def ratio_calibration(result: dict) -> list[str]:
    """The posterior's own candidates against privileged ones, all labelled (ratio_calibration.json)."""
    groups = [g for g in CALIBRATION_GROUPS if g in result["calibration"]]
    edges = result["calibration"][groups[0]]["bins"]
    def edge(b: dict) -> str:
        lo, hi = b["log_ratio"]
        return f"< {hi}" if lo is None else (f">= {lo}" if hi is None else f"[{lo}, {hi})")
    lines = [f"Measured {result['date']} on {result['machine']}: {result['scenes']} development scenes of "
             f"{result['num_objects']} object(s) (seeds {result['seeds'][0]}-{result['seeds'][1]}); per scene the MAP, "
             f"{result['samples']} gHMC samples and {result['mix_grasps']} grasps of the data engine's mix, each labelled "
             f"on the true state (`{result.get('out', 'docs/benchmarks/ratio_calibration.json')}`). Success % per bin of "
             "the ensemble's mean "
             "log r (candidates):", "",
             "| drawn by | all | " + " | ".join(f"log r {edge(b)}" for b in edges) + " |",
             "|---|---|" + "---|" * len(edges)]
    for g in groups:
        c = result["calibration"][g]
        cells = [f"{opt_percent(b['success_rate'])} ({b['candidates']})" if b["candidates"] else "-" for b in c["bins"]]
        lines.append(f"| {CALIBRATION_GROUPS[g]} | {opt_percent(c['success_rate'])} ({c['candidates']}) | "
                     + " | ".join(cells) + " |")
    ch = result["choices"]
    lines += ["", f"The MAP succeeds on {opt_percent(ch['map'])} of the scenes. The top candidate of each pool:", "",
              "| among | by log r | by log r + log p (the MAP's objective) | within-scene AUC of log r |",
              "|---|---|---|---|"]
    lines += [f"| {POOLS[k]} | {opt_percent(ch[k]['top_log_ratio'])} | {opt_percent(ch[k]['top_log_posterior'])} | "
              f"{ch[k]['auc_log_ratio']:.3f} |" for k in POOLS]
    off = result["offsets"]
    lines += ["", "Where the posterior's candidates sit against the centre of their object's box: "
              + "; ".join(f"{k.replace('map', 'the MAP').replace('sample', 'the samples')} "
                          f"{1000 * v['toward_camera_m']:+.1f} mm towards the camera, {1000 * v['across_m']:+.1f} mm across"
                          for k, v in off.items()) + "."]
    back = result.get("map_moved_back_mm", {})
    if len(back) > 1:
        moved = [v for k, v in back.items() if k != "0"]
        lines += ["", "| the MAP moved away from the camera by | " + " | ".join(f"{k} mm" for k in back) + " |",
                  "|---|" + "---|" * len(back),
                  "| success % | " + " | ".join(opt_percent(v["success_rate"]) for v in back.values()) + " |",
                  "| only moved / only the MAP succeeds (sign test p) | - | " + " | ".join(
                      f"{v['only_this_succeeds']} / {v['only_full_succeeds']} ({v['sign_test_p']:.2g})"
                      for v in moved) + " |"]
    return lines


def paired_rounds(result: dict) -> list[str]:
    """Two methods' clutter-removal rounds on the same scenes, side by side and paired (sim_bridge.sim.paired_rounds;
    its JSON is named in the block)."""
    p = result["paired"]
    weights = sorted({(side["weights_fingerprint"] or "?")[:12] for side in result["sides"].values()})
    lines = [f"Measured {result['date']} on {result['machine']}: {result['scenes']} {result.get('scene_type', 'packed')} rounds on scene seeds "
             f"{result['scene_seeds'][0]}-{result['scene_seeds'][1]}, weights " + ", ".join(f"`{w}...`" for w in weights)
             + " (95 % Wilson intervals; the sign test is paired on the rounds, on the objects each cleared).", "",
             "| method | grasps | success % | cleared % | rounds it cleared more of |", "|---|---|---|---|---|"]
    more = {p["a"]: p["rounds_a_cleared_more"], p["b"]: p["rounds_b_cleared_more"]}
    for label, side in result["sides"].items():
        lines.append(f"| `{label}` | {side['grasps']} | {ci_text(side['success_rate'], side['success_rate_ci95'], 100.0)} "
                     f"| {ci_text(side['percent_cleared'], side['percent_cleared_ci95'])} | {more[label]} |")
    lines += ["", f"Level in {p['rounds_level']} rounds; sign test p = {p['sign_test_p']:.2g}; `{p['a']}` cleared "
              f"{p['mean_cleared_difference_a_minus_b']:+.2f} objects per round more than `{p['b']}` on average. "
              "The grasps that failed: " + "; ".join(
                  f"`{label}` " + ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in sorted(
                      side["outcomes"].items(), key=lambda kv: -kv[1]) if k != "success")
                  for label, side in result["sides"].items()) + "."]
    return lines


def candidate_picks(result: dict) -> list[str]:
    """Which labelled candidate each set of weights picks among the posterior's own executed ones
    (sim_bridge.sim.candidate_picks)."""
    first, ceiling = result["first"], result["any"]
    lines = [f"Measured {result['date']} on {result['machine']}: {first['scenes']} held-out scenes of `{result['data']}`, "
             f"the first {result['top']} executed candidates of each (the MAP, then the best-ranked gHMC samples), "
             "labelled in simulation (95 % Wilson intervals; the sign test pairs each pick with the MAP's outcome).", "",
             "| weights | pick: max log r % | only it / only the MAP | p | pick: max log posterior % | AUC pooled | "
             "AUC within a scene |", "|---|---|---|---|---|---|---|"]
    for name, row in result["weights"].items():
        ratio, post = row["max_log_ratio"], row["max_log_posterior"]
        within = f"{row['auc_within_scene']:.3f}" if row["auc_within_scene"] is not None else "-"
        lines.append(f"| {name} (`{result['weights_fingerprints'][name][:12]}...`) | "
                     f"{ci_text(ratio['success_rate'], ratio['success_rate_ci95'], 100.0)} | "
                     f"{ratio['only_it']} / {ratio['only_first']} | {ratio['sign_test_p']:.2g} | "
                     f"{ci_text(post['success_rate'], post['success_rate_ci95'], 100.0)} | {row['auc_pooled']:.3f} | "
                     f"{within} |")
    lines += ["", f"The MAP (the first candidate) succeeds in "
                  f"{ci_text(first['success_rate'], first['success_rate_ci95'], 100.0)} % of the scenes; one of the "
                  f"{result['top']} in {ci_text(ceiling['success_rate'], ceiling['success_rate_ci95'], 100.0)} %."]
    scored = {name: row for name, row in result["weights"].items() if "max_success_odds" in row}
    if scored:  # runs since session 29 score both heads
        lines += ["", "Each score's pick and how well it orders a scene's candidates (AUC within a scene; resolution: "
                      "the mean gap between a scene's successes and failures in units of the score's spread there):",
                  "", "| weights | score | pick % | only it / only the MAP | p | AUC within a scene | resolution |",
                  "|---|---|---|---|---|---|---|"]
        picks = {"log_ratio": "max_log_ratio", "log_posterior": "max_log_posterior", "success_odds": "max_success_odds",
                 "success_odds_robust": "max_success_odds_robust"}
        names = {"log_ratio": "f_1 (log r)", "log_posterior": "f_1 + log p(o=1 \\| x) (the paper's)",
                 "success_odds": "f_1 - f_0 (log odds)", "minus_log_ratio_failure": "-f_0",
                 "success_odds_robust": "f_1 - f_0 - its std over the members"}
        for name, row in scored.items():
            for key, label in names.items():
                if key not in row["auc_within_scene_by"]:  # runs before session 30 have no robust odds
                    continue
                pick = row.get(picks.get(key, ""), None)
                auc, res = row["auc_within_scene_by"][key], row["resolution"][key]
                lines.append(f"| {name} | {label} | "
                             + (f"{ci_text(pick['success_rate'], pick['success_rate_ci95'], 100.0)} | "
                                f"{pick['only_it']} / {pick['only_first']} | {pick['sign_test_p']:.2g} | "
                                if pick else "- | - | - | ")
                             + f"{'-' if auc is None else f'{auc:.3f}'} | {'-' if res is None else f'{res:.2f}'} |")
        spread = {name: row["within_scene_std"] for name, row in scored.items() if "within_scene_std" in row}
        lines += [""] + [f"Within a scene's {result['top']} candidates ({name}) the terms spread by (standard deviation, "
                         f"nats, the mean over scenes): f_1 {sd['log_ratio']:.3f}, log p(o=1 \\| x) "
                         f"{sd['log_prior']:.3f}, f_0 {sd['log_ratio_failure']:.3f}, f_1 - f_0 "
                         f"{sd['success_odds']:.3f}." for name, sd in spread.items()]
    return lines


def consistency_training(result: dict) -> list[str]:
    """The test metrics of round 13's fine-tunes with and without the heads' consistency penalty
    (bayesgrasp_core.train.consistency)."""
    lines = [f"Measured {result['date']} on {result['machine']}: {result['steps']} steps at {result['learning_rate']:g} "
             f"from `{result['init_from']}` on {', '.join(f'`{d}`' for d in result['train_data'])} (shares "
             f"{' / '.join(f'{x:g}' for x in result['train_shares'])}); the six members' ensemble on `{result['test_data']}`.",
             "", "| fine-tune | test AUC | ECE | training wall (s, six members) |", "|---|---|---|---|"]
    lines += [f"| {name} | {row['ensemble_auc']:.3f} | {row['ensemble_ece']:.3f} | {row['train_wall_s']:.0f} |"
              for name, row in result["runs"].items()]
    return lines


def view_outcomes(result: dict) -> list[str]:
    """Success of the posterior's executed candidates by the angle between the jaw's closing axis and the view
    (sim_bridge.sim.view_outcomes)."""
    scored = "weights_fingerprint" in result  # --weights: the members' prediction beside each observed rate
    by = f", scored by the weights `{result['weights_fingerprint'][:12]}...`" if scored else ""
    lines = [f"Measured {result['date']} on {result['machine']}: the posterior proposal's trials of "
             f"{', '.join(f'`{d}`' for d in result['data'])} ({result['scenes_with_posterior_trials']} scenes, a "
             "random camera azimuth each), by the angle between the closing axis and the horizontal viewing direction "
             f"(0 deg: the jaw closes along the view; 95 % Wilson intervals){by}.", ""]
    header = ["closing axis to view", "MAP: trials", "MAP success %", *(["MAP predicted %"] if scored else []),
              "MAP collision on approach %", "all candidates: trials", "success %",
              *(["predicted %", "AUC in the bin"] if scored else [])]
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for m, a in zip(result["map"], result["all_posterior"]):
        lo, hi = m["angle_deg"]
        map_rate = ci_text(m["success_rate"], m["success_rate_ci95"], 100.0) if m["trials"] else "-"
        collision = m["outcome_shares"].get("collision_on_approach")
        all_rate = ci_text(a["success_rate"], a["success_rate_ci95"], 100.0) if a["trials"] else "-"
        auc = "-" if a.get("auc") is None else f"{a['auc']:.3f}"
        cells = [f"{lo:.0f}-{hi:.0f} deg", m["trials"], map_rate,
                 *([opt_percent(m["predicted_success"])] if scored else []), opt_percent(collision), a["trials"],
                 all_rate, *([opt_percent(a["predicted_success"]), auc] if scored else [])]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    p = result["prefer_across"]
    lines += ["", f"Executing instead the first of each scene's first {p['top']} candidates that closes at least "
                  f"{p['min_angle_deg']:.0f} deg across the view: {100 * p['success_rate']:.1f} % against the MAP's "
                  f"{100 * p['map_success_rate']:.1f} % on the same {p['scenes']} scenes (only it {p['only_it']}, only "
                  f"the MAP {p['only_map']}; sign test p = {p['sign_test_p']:.2g})."]
    return lines


def hidden_side(result: dict) -> list[str]:
    """The first of a scene's ranked candidates free of the continued object cloud, per depth, against the MAP
    (sim_bridge.sim.hidden_side)."""
    lines = [f"Measured {result['date']} on {result['machine']}: per scene the first {result['top']} posterior "
             "candidates of each data set (the proposing weights' MAP first), executed from the same state; the first "
             "free of the object cloud continued d behind itself, paired with the MAP (95 % Wilson intervals, sign "
             f"test). Blocked: the share of candidates the test refuses (closing within {result['along_view_deg']:.0f} "
             "deg of the view: along it).", "",
             "| data | MAP % | d | blocked | blocked along the view | first free % | only it / only the MAP | p |",
             "|---|---|---|---|---|---|---|---|"]
    for name, data in result["data"].items():
        map_cell = f"{ci_text(data['map_success_rate'], data['map_ci95'], 100.0)} ({data['scenes']} scenes)"
        for k, row in enumerate(data["depths"]):
            lines.append(f"| {f'`{name}`' if k == 0 else ''} | {map_cell if k == 0 else ''} | "
                         f"{100 * row['depth_m']:.0f} cm | {100 * row['blocked_share']:.0f} % | "
                         f"{opt_percent(row['blocked_share_along_view'])} | "
                         f"{ci_text(row['first_free_success_rate'], row['first_free_ci95'], 100.0)} | "
                         f"{row['only_it']} / {row['only_map']} | {row['sign_test_p']:.2g} |")
    return lines


def occupancy_gate(result: dict) -> list[str]:
    """The first of a scene's ranked candidates whose swept volume's occupancy is at most tau, per tau (and with the
    continued cloud's verdict added), against the MAP (sim_bridge.sim.occupancy_gate)."""
    depth_cm = 100 * result["hidden_depth_m"]
    lines = [f"Measured {result['date']} on {result['machine']}: per scene the first {result['top']} posterior "
             "candidates of each data set (the proposing weights' MAP first), executed from the same state; the first "
             f"whose swept volume's occupancy (weights `{result['weights_fingerprint'][:12]}...`) is at most tau, "
             f"and the first that is also free of the object cloud continued {depth_cm:.0f} cm behind itself "
             "(\"or hidden\"), paired with the MAP (95 % Wilson intervals, sign test). Blocked: the share of "
             "candidates the test refuses. AUC: of minus the occupancy, for the trials' success, over all "
             "candidates.", "",
             "| data | MAP % | AUC | test | blocked | first free % | only it / only the MAP | p |",
             "|---|---|---|---|---|---|---|---|"]
    for name, data in result["data"].items():
        rows = [(f"tau = {r['gate']:.2f}", r) for r in data["gates"]]
        if "hidden_only" in data:
            rows.append((f"hidden {depth_cm:.0f} cm alone", data["hidden_only"]))
            rows += [(f"tau = {r['gate']:.2f} or hidden", r) for r in data["gates_with_hidden"]]
        head = (f"`{name}`", f"{ci_text(data['map_success_rate'], data['map_ci95'], 100.0)} ({data['scenes']} scenes)",
                f"{data['auc_free_occupancy']:.3f}")
        for k, (label, row) in enumerate(rows):
            cells = head if k == 0 else ("", "", "")
            lines.append(f"| {' | '.join(cells)} | {label} | {100 * row['blocked_share']:.0f} % | "
                         f"{ci_text(row['first_free_success_rate'], row['first_free_ci95'], 100.0)} | "
                         f"{row['only_it']} / {row['only_map']} | {row['sign_test_p']:.2g} |")
    return lines


def segmentation(result: dict) -> list[str]:
    """Each U-Net's pooled precision, recall and IoU against the simulator's masks
    (bayesgrasp_core.train.segmentation_eval)."""
    lines = [f"Measured {result['date']} on {result['machine']}: pixel counts pooled over every frame of each data "
             "set, the U-Net at its serving threshold against the simulator's object mask.", "",
             "| U-Net | weights | data | frames | precision % | recall % | IoU % |", "|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        lines.append(f"| {r['weights']} | `{r['fingerprint'][:12]}...` | `{r['data']}` | {r['frames']} | "
                     f"{100 * r['precision']:.1f} | {100 * r['recall']:.1f} | {100 * r['iou']:.1f} |")
    return lines


def confidence_curve(result: dict) -> list[str]:
    """The executed grasps' success per bin of the posterior's score, and each threshold's cut rounds
    (sim_bridge.sim.confidence_curve; its JSON is named in the block)."""
    lines = []
    for label, run in result["runs"].items():
        seeds = run["scene_seeds"]
        lines += [f"Measured {result['date']} on {result['machine']}: `{label}`, {run['curve'][0]['rounds']} "
                  f"{run['scene_type']} rounds on scene seeds {seeds[0]}-{seeds[1]}, weights "
                  f"`{(run['weights_fingerprint'] or '?')[:12]}...`; the score `{result['score']}` of every executed "
                  "grasp (95 % Wilson intervals).", "",
                  "| score | grasps | success % | mean score |", "|---|---|---|---|"]
        for row in run["calibration"]:
            if row["grasps"]:
                lines.append(f"| [{row['bin'][0]:g}, {row['bin'][1]:g}) | {row['grasps']} | "
                             f"{ci_text(row['success_rate'], row['success_rate_ci95'], 100.0)} | "
                             f"{row['mean_score']:.2f} |")
        aucs = run.get("auc", {})
        if aucs:
            lines += ["", "Telling the executed grasps' successes from their failures, AUC (0.5: chance; below: the "
                      "lower, the likelier a success): " + "; ".join(
                          f"`{name}` {v['auc']:.2f}" for name, v in aucs.items()) + "."]
        lines += ["", "Refusing (which ends the round, the protocol's \"no grasp found\") every grasp scored below "
                  "the threshold:", "", "| threshold | grasps | success % | cleared % | rounds it ended |",
                  "|---|---|---|---|---|"]
        for row in run["curve"]:
            lines.append(f"| {row['threshold']:g} | {row['grasps']} | "
                         f"{ci_text(row['success_rate'], row['success_rate_ci95'], 100.0)} | "
                         f"{ci_text(row['percent_cleared'], row['percent_cleared_ci95'])} | "
                         f"{row['rounds_ended_by_threshold']} |")
        lines.append("")
    return lines[:-1]
