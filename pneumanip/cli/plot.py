"""``pneumanip plot``: a run's step response or a sweep's histograms, to a PNG (pneumanip.plots)."""

from pneumanip.cli.common import EXIT_OK, OutputFile, check_writable


def add_parser(sub) -> None:
    p = sub.add_parser("plot", help="draw a run (RUN.rrd, TRACE.csv) or a sweep (RUNS.jsonl, RUNS.parquet)")
    p.add_argument("input", metavar="FILE", help="a recording (.rrd), a trace (.csv) or a sweep's results (.jsonl)")
    p.add_argument("-o", "--out", action=OutputFile, metavar="FILE.png",
                   help="the picture (default: FILE with the suffix .png)")
    p.add_argument("--axis", help="the axis to draw (default: the scene's main axis)")
    p.add_argument("--scene", help="the scene a sweep ran (default: the one whose axes the results name)")


def cmd_plot(args) -> int:
    import os
    from pathlib import Path

    from pneumanip.plots import plot, require_matplotlib

    os.environ.setdefault("RUST_LOG", "off")  # rerun's own log lines on a cut-short recording would follow our one

    require_matplotlib()
    out = args.out or str(Path(args.input).with_suffix(".png"))
    check_writable(out, "-o")
    written = plot(args.input, out, axis=args.axis, scene=args.scene)
    print(f"plot: {written}")
    return EXIT_OK
