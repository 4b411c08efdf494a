"""``sdt draw-rows``: name the template rows a model's seeded takes draw from, in a new model file.

    sdt draw-rows MODEL -o OUT [--share 0.333 | --all]

Writes ``OUT``: ``MODEL``'s weights unchanged, with ``draw_rows`` in its config set to the highest ``--share`` of
its rows by probe gesture size (:func:`sdt_core.evaluation.draw_rows.livelier_rows`), or cleared with ``--all``. The
source file is never changed, and an existing ``OUT`` is kept unless ``--force``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from ..errors import SdtError


def cmd_draw_rows(args: argparse.Namespace) -> int:
    from ..evaluation.draw_rows import livelier_rows
    from ..formats.checkpoint import load_model, save_with_config

    source, out = Path(args.model), Path(args.output)
    if out.resolve() == source.resolve():
        raise SdtError(f"{out}: the new model file must not replace its source; name another file")
    if out.exists() and not args.force:
        raise SdtError(f"{out} exists; --force replaces it")
    model = load_model(source)
    rows = None if args.all else livelier_rows(model, args.share)
    config = dataclasses.replace(model.config, draw_rows=rows)
    save_with_config(source, config, out)
    print(json.dumps({"output": str(out), "templates": model.num_templates,
                      "draw_rows": len(rows) if rows is not None else "all"}))
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    from ..evaluation.draw_rows import DEFAULT_SHARE

    p = sub.add_parser("draw-rows", help="a copy of a model whose seeded takes (random, drift) draw from its "
                       "livelier template rows")
    p.add_argument("model", help="model file (.safetensors)")
    p.add_argument("-o", "--output", required=True, help="the new model file to write")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--share", type=float, default=DEFAULT_SHARE,
                       help=f"share of the rows to keep, those of largest gesture size (default {DEFAULT_SHARE:.3f})")
    group.add_argument("--all", action="store_true", help="draw from every row again")
    p.add_argument("--force", action="store_true", help="replace OUT if it exists")
    p.set_defaults(func=cmd_draw_rows)


__all__ = ["add_parser", "cmd_draw_rows"]
