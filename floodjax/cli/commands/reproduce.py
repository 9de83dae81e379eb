"""``floodjax reproduce``: every figure and reported number of the paper, side by side."""

from __future__ import annotations

from pathlib import Path

from ..common import CLIError, add_json_argument, print_json

#: the job ids of :data:`floodjax.reproduce.JOBS`, listed here so that building the parser
#: imports no JAX (a test checks they agree)
JOB_IDS = ("fig1", "fig2", "fig3", "fig4", "fig5", "fig6", "fig7", "fig9", "heel", "fig10", "fig11", "fig12ab", "fig12c",
           "fig13", "fig14")
#: the presets of :data:`floodjax.reproduce.PRESETS`
PRESETS = ("calibrated", "provisional")


def register(sub):
    p = sub.add_parser(
        "reproduce",
        help="redraw the paper's figures and compare its numbers with floodjax's",
        description="Recompute every figure of Murashige, Yamada & Aihara (2000) (Figs 1-7 on floodjax's SYNTHETIC "
        "stand-in for the unpublished tank record; Fig. 9; the still-water heels; Figs 10-14 with the flooded ship "
        "of --preset) and write DIR/index.html and DIR/index.md: each figure with the paper's caption in floodjax's "
        "words, the parameters and where they come from, the wall time, and the paper's numbers beside floodjax's "
        "with the difference and a verdict. Resumable: a job whose inputs (parameters, sizes, preset, floodjax "
        "and job version) are unchanged is reused. Progress on stderr.",
    )
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder (created)")
    p.add_argument("--quick", action="store_true", help="small sizes: a smoke run of a few minutes")
    p.add_argument("--only", default=None, metavar="IDS",
                   help=f"comma-separated figures to run (default all): {', '.join(JOB_IDS)}; aliases fig12, sec2")
    p.add_argument("--preset", default="calibrated", choices=PRESETS,
                   help="flooded-ship coefficients (default calibrated; see docs/coefficients.md)")
    p.add_argument("--force", action="store_true", help="recompute even the jobs whose inputs are unchanged")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument("--no-compilation-cache", action="store_true",
                   help="do not use JAX's persistent compilation cache ($FLOODJAX_CACHE_DIR or ~/.cache/floodjax/xla)")
    add_json_argument(p)
    p.set_defaults(func=run)


def run(args) -> int:
    import sys

    from ...reproduce import reproduce

    if not args.no_compilation_cache:
        from ...continuation import enable_compilation_cache

        enable_compilation_cache()
    if args.only is not None and not args.only.strip(",").strip():
        raise CLIError("--only: give at least one figure id")
    res = reproduce(args.out, quick=args.quick, only=args.only, preset=args.preset, force=args.force,
                    progress=None if args.quiet else sys.stderr)
    if args.json:
        print_json(res.to_dict())
    else:
        d = res.to_dict()
        print(f"report: {res.index_html} (and {res.index_md.name}); ran {len(res.ran)}, reused {len(res.skipped)}, "
              f"failed {len(res.failed)}; {res.wall_s:.0f} s")
        print("verdicts: " + ", ".join(f"{k}: {v}" for k, v in d["verdicts"].items() if v))
        for jid in res.failed:
            rec = next(r for r in res.records if r["id"] == jid)
            print(f"  {jid} FAILED: {rec.get('error')}", file=sys.stderr)
    return 1 if res.failed else 0
