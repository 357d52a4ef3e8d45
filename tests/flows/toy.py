"""Toy-size overrides shared by the flow tests: the whole method in seconds."""
import contextlib
import io

from bigrasp.cli import main

TOY_DATA = ["data.categories=[mug,pan]", "data.objects_per_category=3", "data.train_per_category=2",
            "data.n_points=256", "data.workers=1", "crowd.n_workers=8"]
SMALL = "[16,32,32,32,64]"
SMALL_DEC = "[32,32,16]"
TOY_TRAIN = [
    "train.sspn.epochs=2", "train.sspn.points_per_object=200",
    "train.correction.epochs=2", "train.correction.n_points=256",
    f"train.correction.encoder_widths={SMALL}", f"train.correction.decoder_widths={SMALL_DEC}",
    "train.bspn.epochs=6", "train.bspn.K=2", "train.bspn.M=2", "train.bspn.m=2", "train.bspn.n_points=256",
    "train.bspn.batch_size=2", f"train.bspn.enc_widths={SMALL}", f"train.bspn.dec_widths={SMALL_DEC}",
    "train.bcpn.epochs=3", "train.bcpn.n_points=256", "train.bcpn.batch_size=2",
    f"train.bcpn.enc_widths={SMALL}", f"train.bcpn.dec_widths={SMALL_DEC}",
    "inference.refine.max_iters=30", "grasp.objects_per_category=1",
]


def run_cli(*argv: str) -> tuple[int, str, str]:
    """The command in-process; what it prints itself (not Prefect's log handler) is captured."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()
