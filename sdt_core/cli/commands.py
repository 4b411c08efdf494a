"""The ``sdt`` command line: generate, preview, demo, info, import-reference, bench, usd-inspect, ..."""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

from ..errors import SdtError

log = logging.getLogger("sdt")


def cmd_generate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ..inference.generate_file import generate_file
    from ..inference.template_choice import TemplateChoice
    from ..inference.windows import WindowConfig

    choice = TemplateChoice.parse(args.template)  # parsed once, here at the command line
    out = Path(args.output) if args.output else Path(args.audio).with_suffix(f".take.{args.format}")
    try:
        windows = WindowConfig(args.window, args.overlap)
    except ValueError as exc:
        raise SdtError(str(exc)) from exc
    with tqdm(total=0, unit="frame", desc="generating", disable=args.quiet, leave=False) as bar:
        def progress(stage: str, done: int, total: int) -> None:
            if stage == "generating":
                bar.total = total
                bar.update(done - bar.n)

        take = generate_file(args.audio, out, model=args.model, template=choice, seed=args.seed, windows=windows,
                             temperature=args.temperature, fmt=args.format, progress=progress).take
    summary = {"output": str(out), "frames": take.num_frames, "fps": take.fps, "duration_s": round(take.duration, 3),
               "template": take.template_info, "model_id": take.model_id}
    print(json.dumps(summary))
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    from ..formats.checkpoint import read_header

    path = Path(args.model)
    if path.suffix == ".pth":
        from ..formats.reference_import import load_reference

        model = load_reference(path, args.vae)
        cfg, size, tensors = model.config, path.stat().st_size, len(model.state_dict())
        fmt = "reference checkpoint (.pth)"
    else:
        header = read_header(path)
        cfg, size, tensors, fmt = header.config, header.size_bytes, len(header.tensors), \
            f"sdt-gestures model, format version {header.format_version}"
    info = {
        "file": str(path), "format": fmt, "size_bytes": size, "tensors": tensors, "name": cfg.name,
        "template_kind": cfg.template_kind, "templates": cfg.num_templates, "template_frames": cfg.template_frames,
        "generator": ({"channels": cfg.generator.channels, "norm": cfg.generator.norm,
                       "points": cfg.generator.num_points, "template_dim": cfg.generator.template_dim}
                      if cfg.generator else None),
        "pose_encoder": cfg.vae is not None, "pose_decoder": cfg.vae_decoder,
        "speaker": (cfg.speaker or {}).get("name") if cfg.speaker else None,
        "fps": cfg.audio.fps, "sample_rate": cfg.audio.sample_rate, "notes": cfg.notes,
        "draw_rows": len(cfg.draw_rows) if cfg.draw_rows is not None else "all",
    }
    if cfg.family != "sdt":  # a baseline: its family and the family's own config
        import dataclasses

        from ..models.registry import describe

        info.update(family=cfg.family, family_description=describe(cfg.family),
                    family_config=dataclasses.asdict(cfg.family_config))
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        for key, value in info.items():
            print(f"{key:>15}: {value}")
    return 0


def cmd_import_reference(args: argparse.Namespace) -> int:
    from ..data import SPEAKER_STATS
    from ..formats.atomic import check_can_write, check_not_input
    from ..formats.checkpoint import save_model
    from ..formats.reference_import import load_reference
    from ..keypoints import load_reference_speaker_stats

    inputs = [p for p in (args.checkpoint, args.vae, args.stats) if p]
    check_can_write(check_not_input(args.output, inputs, "model file"))
    stats = None
    if args.speaker:
        stats = load_reference_speaker_stats(args.stats or SPEAKER_STATS, args.speaker)
    model = load_reference(args.checkpoint, args.vae, speaker=stats, name=args.name)
    out = save_model(model, args.output, half=args.half)
    print(json.dumps({"output": str(out), "template_kind": model.config.template_kind,
                      "templates": model.num_templates, "speaker": args.speaker}))
    return 0


def cmd_preview(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ..formats.atomic import check_not_input
    from ..render.preview import PreviewOptions, make_preview

    options = PreviewOptions(renderer=args.renderer, audio=args.audio, silent=args.no_audio, source=args.source,
                             source_keypoints=args.source_keypoints, weights=args.weights)
    takes = [Path(args.take), *map(Path, args.side_by_side or [])]
    out = Path(args.output) if args.output else takes[0].with_suffix(".mp4")
    check_not_input(out, [*takes, *([args.audio] if args.audio else [])], "video")
    with tqdm(total=0, unit="frame", desc="drawing", disable=args.quiet, leave=False) as bar:
        def progress(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)

        result = make_preview(takes, out, options, progress=progress)
    print(json.dumps(result.to_dict()))
    return 0


def cmd_train_renderer(args: argparse.Namespace) -> int:
    from ..render.train_command import run

    return run(args)


def cmd_demo(args: argparse.Namespace) -> int:
    from .demo import run_demo

    run_demo(Path(args.out), seed=args.seed)
    return 0


def cmd_prepare(args: argparse.Namespace) -> int:
    from ..dataset.prepare import PrepareConfig, prepare_speaker

    config = PrepareConfig(start_frame=args.start_frame, stride=args.stride, train_fraction=args.train_fraction,
                           idle_clips=args.idle_clips, max_shoulder_deviation=args.max_shoulder_deviation)
    report = prepare_speaker(args.raw, args.root, args.speaker, config, progress=not args.quiet)
    print(report.summary())
    return 0


def cmd_prepare_video(args: argparse.Namespace) -> int:
    from ..video.extract import run

    return run(args)


def cmd_check_data(args: argparse.Namespace) -> int:
    from ..dataset.layout import scan

    usable, problems = scan(args.root, args.speaker)
    for record, reason in problems:
        print(f"{record.where()}: {reason}")
    print(json.dumps({"usable": len(usable), "problems": len(problems)}))
    return 1 if problems else 0


def cmd_train(args: argparse.Namespace) -> int:
    from ..training.config import load_config
    from ..training.loop import train

    if args.resume:
        if args.config:
            raise SdtError("--resume continues a run with its saved config; give no CONFIG with it")
        overrides = dict(item.partition("=")[::2] for item in args.set or [])
        final = train(None, resume=Path(args.resume), overrides=overrides, progress=not args.quiet)
    else:
        final = train(load_config(args.config, args.set or []), progress=not args.quiet)
    print(json.dumps({"model": str(final)}))
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from ..evaluation.beats import BeatConfig
    from ..evaluation.report import EvalSettings, run_evaluation

    settings = EvalSettings(seed=args.seed, diversity_samples=args.diversity_samples,
                            beats=BeatConfig(order=args.bc_order, threshold=args.bc_threshold, sigma_s=args.bc_sigma),
                            temperature=args.temperature)
    run_evaluation(args.checkpoints, args.data, args.speaker, args.vae, out_dir=args.out, settings=settings)
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import run_benchmark

    run_benchmark(model_path=args.model, seconds=args.seconds, long_minutes=args.long_minutes,
                  output=args.output)
    return 0


def _frame_list(text: str) -> list[float]:
    try:
        return [float(part) for part in text.split(",") if part.strip()]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"frames must be numbers separated by commas, got {text!r}") from exc


def cmd_usd_inspect(args: argparse.Namespace) -> int:
    from ..usdskel.readback import compliance, read_joint_transforms, to_json

    readback = to_json(read_joint_transforms(args.file, args.frames or []))
    checks = compliance(args.file)
    readback["compliance"] = checks
    failed = bool(checks["failed_checks"] or checks["errors"])
    if args.json:
        print(json.dumps(readback))
    else:
        audio = readback["audio"]
        print(f"{'file':>16}: {readback['path']}")
        print(f"{'skel root':>16}: {readback['skel_root']}")
        print(f"{'skeleton':>16}: {readback['skeleton']} ({len(readback['joint_order'])} joints)")
        print(f"{'animation':>16}: {readback['animation']}")
        print(f"{'time codes':>16}: {readback['start']:g}..{readback['end']:g} at {readback['fps']:g} per second")
        print(f"{'up, m per unit':>16}: {readback['up_axis']}, {readback['meters_per_unit']:g}")
        for mesh in readback["meshes"]:
            print(f"{'mesh':>16}: {mesh['path']} ({mesh['points']} points, {mesh['faces']} faces, "
                  f"{mesh['influences_per_point']} influences, skeleton {mesh['skeleton']})")
        if audio:
            print(f"{'audio':>16}: {audio['path']} {audio['file_path']} -> {audio['resolved']} "
                  f"({audio['start_time']:g}..{audio['end_time']:g}, {audio['aural_mode']})")
        for frame, joints in readback["skel_transforms"].items():
            print(f"{'frame ' + frame:>16}: " + ", ".join(
                f"{name} at ({m[0][3]:.4f}, {m[1][3]:.4f}, {m[2][3]:.4f})" for name, m in list(joints.items())[:3])
                + (" ..." if len(joints) > 3 else ""))
        verdict = "failed" if failed else "passed"
        print(f"{'compliance':>16}: {verdict} ({len(checks['failed_checks'])} failed checks, "
              f"{len(checks['errors'])} errors, {len(checks['warnings'])} warnings)")
    for line in checks["failed_checks"] + checks["errors"] + checks["warnings"]:
        print(line, file=sys.stderr)
    return 1 if failed and args.check else 0


def _cmd_styles(args: argparse.Namespace) -> int:
    from .styles import cmd_styles

    return cmd_styles(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sdt", description="Speech -> 2D upper-body gesture keypoints (SDT).")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", required=True)

    g = sub.add_parser("generate", help="speech audio -> a take of keypoints (.npz or .json)")
    g.add_argument("audio", help="speech file: wav, flac, ogg or mp3, any sample rate and channel count")
    g.add_argument("-o", "--output", help="take file to write (default: next to the audio, .take.npz)")
    g.add_argument("-m", "--model", help="model file (.safetensors); default: the shipped default model")
    g.add_argument("-t", "--template", default="drift",
                   help="drift[:HOLD_S[:EASE_S]] (a style that shifts every ~2 s, from rows drawn from the seed) | "
                   "random (one row drawn from the seed) | row:I | blend:I:J:W | vector:FILE | normal "
                   "(default: drift)")
    g.add_argument("-s", "--seed", type=int, help="seed of the take; the same audio, model and seed give the "
                   "same take (default: a fresh seed, printed and stored)")
    g.add_argument("--temperature", type=float, help="sampling temperature of a stochastic model (MoGlow): "
                   "lower gives calmer takes (default: the model's own, 1.0)")
    g.add_argument("--format", choices=("npz", "json"), default="npz", help="take file format")
    g.add_argument("--window", type=int, default=360,
                   help="longest generator window in frames (default 360 = 24 s)")
    g.add_argument("--overlap", type=int, default=30, help="minimum overlap of windows in frames (default 30)")
    g.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    g.set_defaults(func=cmd_generate)

    i = sub.add_parser("info", help="describe a model file (ours or a reference .pth)")
    i.add_argument("model")
    i.add_argument("--vae", help="Pose2Pose checkpoint to load with a reference .pth")
    i.add_argument("--json", action="store_true", help="print JSON")
    i.set_defaults(func=cmd_info)

    r = sub.add_parser("import-reference", help="convert reference checkpoints (.pth) to our format")
    r.add_argument("checkpoint", help="Voice2Pose checkpoint (sdt_bp, sdt_vae or s2g)")
    r.add_argument("-o", "--output", required=True, help="model file to write (.safetensors)")
    r.add_argument("--vae", help="Pose2Pose checkpoint: FTD encoder, decoder, and SDT-VAE's template table")
    r.add_argument("--speaker", help="speaker whose statistics map the output to pixels (e.g. oliver)")
    r.add_argument("--stats", help="statistics table (default: the reference's, shipped in the package)")
    r.add_argument("--name", help="model name stored in the file (default: the checkpoint's file name)")
    r.add_argument("--half", action="store_true", help="store weights as float16")
    r.set_defaults(func=cmd_import_reference)

    p = sub.add_parser("preview", help="a take as a 2-D video with its speech (H.264 + AAC mp4): skeleton, or a "
                       "photo warped part by part")
    p.add_argument("take", help="take file (.npz or .json)")
    p.add_argument("-o", "--output", help="video to write (default: beside the take, .mp4)")
    p.add_argument("--audio", type=Path, help="speech to mux in (default: the take's own audio file, found by its "
                   "name beside the take or in the current folder and checked by its SHA-256)")
    p.add_argument("--no-audio", action="store_true", help="a silent video")
    p.add_argument("--side-by-side", nargs="+", metavar="TAKE", help="more takes of the same speech, drawn beside "
                   "the first, each labelled with its template")
    p.add_argument("--renderer", choices=("skeleton", "warp"), default="skeleton",
                   help="skeleton lines (default) or the image-warp renderer on --source")
    p.add_argument("--source", type=Path, help="warp: a photo of the person to animate (jpg, png)")
    p.add_argument("--source-keypoints", type=Path, help="warp: the photo's keypoints (an npz with pose (137, 3) "
                   "or (1, 3, 137), as sdt prepare-video writes); default: MediaPipe on the photo (.venv-pose)")
    p.add_argument("--weights", type=Path, help="warp: a renderer trained on this person (sdt train-renderer); "
                   "default: the coarse warp alone")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_preview)

    from ..render.train_command import add_arguments as renderer_arguments

    tr = sub.add_parser("train-renderer", help="a per-person image-warp renderer from one video prepared by "
                        "sdt prepare-video; prints L1, SSIM and PSNR on the video's last 20 %% of frames")
    renderer_arguments(tr)
    tr.set_defaults(func=cmd_train_renderer)

    d = sub.add_parser("demo", help="the whole product on the bundled speech: take, preview video, summary")
    d.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    d.add_argument("-s", "--seed", type=int, default=0, help="seed of the demo take (default 0)")
    d.set_defaults(func=cmd_demo)

    pr = sub.add_parser("prepare", help="raw per-video keypoints + audio -> cleaned 64-frame training clips")
    pr.add_argument("raw", help="folder of <video>.npz (pose (N, 3, 137) at 15 fps) + <video>.wav/.flac")
    pr.add_argument("--root", required=True, help="dataset root to write (the folder holding speaker folders)")
    pr.add_argument("--speaker", required=True, help="speaker folder name")
    pr.add_argument("--start-frame", type=int, default=0, help="first frame of the first clip (default 0)")
    pr.add_argument("--stride", type=int, default=5, help="frames between clip starts (default 5)")
    pr.add_argument("--train-fraction", type=float, default=0.8, help="share of each video's clips for training")
    pr.add_argument("--idle-clips", type=int, default=13, help="clips left out between train and dev (default 13)")
    pr.add_argument("--max-shoulder-deviation", type=float, default=0.5,
                    help="drop frames whose shoulder width is this far from the video's median (default 0.5)")
    pr.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    pr.set_defaults(func=cmd_prepare)

    from ..video.extract import add_arguments

    pv = sub.add_parser("prepare-video", help="a video -> raw keypoints (MediaPipe Holistic, OpenPose-137 at 15 fps) "
                        "+ 16 kHz audio for `sdt prepare`; needs .venv-pose (scripts/pose_env.sh)")
    add_arguments(pv)
    pv.set_defaults(func=cmd_prepare_video)

    cd = sub.add_parser("check-data", help="list the unusable clips of a prepared speaker")
    cd.add_argument("root")
    cd.add_argument("speaker")
    cd.set_defaults(func=cmd_check_data)

    t = sub.add_parser("train", help="train a variant (none, bp, bp-frame, vae, sdt-vae); torchrun for DDP")
    t.add_argument("config", nargs="?", help="training config (.toml or .json); omitted: the defaults")
    t.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a config key, dotted for sections (e.g. --set optim.lr=3e-4); repeatable")
    t.add_argument("--resume", metavar="RUN_DIR", help="continue the run in RUN_DIR from its newest checkpoint")
    t.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    t.set_defaults(func=cmd_train)

    e = sub.add_parser("evaluate", help="L2, E_lip, FTD and motion measures of checkpoints on a dataset's dev split")
    e.add_argument("checkpoints", nargs="+", help="model files (.safetensors)")
    e.add_argument("--data", required=True, help="dataset root (the folder holding speaker folders)")
    e.add_argument("--speaker", required=True, help="speaker folder name")
    e.add_argument("--vae", required=True, help="pose VAE trained on this dataset's train split (for FTD)")
    e.add_argument("--out", help="folder for results.csv, results.md, results.json, reference.json and "
                                 "template_pca.png")
    e.add_argument("-s", "--seed", type=int, default=0, help="seed of the random template draws (default 0)")
    e.add_argument("--diversity-samples", type=int, default=5,
                   help="templates per clip for the diversity measure (default 5; 1 skips it)")
    e.add_argument("--temperature", type=float, help="sampling temperature of the stochastic models (MoGlow) "
                   "(default: each model's own; the others ignore it)")
    e.add_argument("--bc-order", type=int, default=3, help="beat consistency: local-minimum order in frames (3)")
    e.add_argument("--bc-threshold", type=float, default=0.3,
                   help="beat consistency: minimum normalised speed of a motion beat (0.3)")
    e.add_argument("--bc-sigma", type=float, default=0.3, help="beat consistency: score width in seconds (0.3)")
    e.set_defaults(func=cmd_evaluate)

    b = sub.add_parser("bench", help="measure load time, speed, memory and convolution efficiency")
    b.add_argument("-m", "--model", help="model file (default: the shipped default model)")
    b.add_argument("--seconds", type=float, default=60.0, help="speech length of the speed test (default 60)")
    b.add_argument("--long-minutes", type=float, default=30.0, help="speech length of the memory test (default 30)")
    b.add_argument("-o", "--output", help="also write the figures as JSON here")
    b.set_defaults(func=cmd_bench)

    st = sub.add_parser("styles", help="measure the template rows of a model (hand height, handedness, gesture "
                        "size) and draw their thumbnails, for the add-on's style browser")
    st.add_argument("-m", "--model", help="model file (default: the shipped default model)")
    st.add_argument("--rows", help="rows to measure, e.g. 0-99,1024,3526 (default: all); added to the table")
    st.add_argument("-o", "--output", help="folder to write (default: the user's cache folder for this model)")
    st.add_argument("--json-progress", action="store_true", help="print progress as JSON lines")
    st.set_defaults(func=_cmd_styles)

    from .draw_rows import add_parser as add_draw_rows

    add_draw_rows(sub)

    u = sub.add_parser("usd-inspect", help="read a UsdSkel file back: prims, time codes, joints, compliance")
    u.add_argument("file", help="USD file (.usd, .usda, .usdc)")
    u.add_argument("--frames", type=_frame_list, help="time codes to evaluate the joints at, e.g. 1,10,20")
    u.add_argument("--json", action="store_true", help="print everything as JSON (matrices in Blender's convention)")
    u.add_argument("--check", action="store_true",
                   help="exit 1 when UsdUtils.ComplianceChecker reports failed checks or errors")
    u.set_defaults(func=cmd_usd_inspect)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["worker"]:  # the add-on's process protocol: JSON lines on stdout, no argparse chatter
        from ..worker.serve import main as worker_main

        return worker_main(argv[1:])
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, format="%(levelname)s %(message)s")
    start = time.perf_counter()
    try:
        code = args.func(args)
    except SdtError as exc:
        print(f"sdt {args.command}: error: {exc}", file=sys.stderr)
        return 2
    log.debug("%s took %.2f s", args.command, time.perf_counter() - start)
    return code


if __name__ == "__main__":
    sys.exit(main())
