"""Training, as in CaDNET: backbones per frame first, then the LSTM on sequences of frozen
backbone features.

  python -m navmodels.train frame --modality rgb   --data DATA --eval EVAL --out runs/rgb
  python -m navmodels.train frame --modality fused --data DATA --eval EVAL --out runs/fused --init runs/rgb
  python -m navmodels.train lstm  --frame runs/fused --data DATA --eval EVAL --out runs/fused_lstm

Loss on the 12 values: mean |t - t*| on normalised translation + beta * mean |R - R*| over the 9
rotation entries (seed 002's linearly weighted loss) + lambda * ||R^T R - I||^2 (orthogonality).
Augmentation: brightness, and with --roll-deg / --tilt-deg frames (frame) or turned copies of
whole sequences (lstm --turn-copies) as a camera turned about its optical centre saw them
(augment.py). Fixed seeds; deterministic algorithms where torch has them.
"""

import argparse
import json
import math
import os
import time

import numpy as np
import torch
from torch import nn

from . import augment, geometry
from .data import Dataset
from .net import DEPTH_SCALE, RGB_MEAN, RGB_STD, T_MEAN, T_STD, DepthBackbone, FrameHead, Recurrent, RGBBackbone

T_MEAN_T = torch.tensor(T_MEAN)
T_STD_T = torch.tensor(T_STD)


def seed_everything(seed):
    torch.manual_seed(seed)
    np.random.seed(seed)
    torch.use_deterministic_algorithms(True, warn_only=True)


def rgb_input(pooled_u16, gain=None, turn=None):
    """turn: (rotations [N,3,3], augment.Camera) to show the frames as turned cameras saw them."""
    x = torch.from_numpy(np.asarray(pooled_u16, dtype=np.float32)) * (1.0 / (4 * 255.0))
    if turn is not None:
        x = augment.warp_rgb(x, *turn)
    if gain is not None:
        x = torch.clamp(x * gain.view(-1, 1, 1, 1), 0.0, 1.0)
    return (x - RGB_MEAN) / RGB_STD


def depth_input(depth_f16, turn=None):
    d = torch.from_numpy(np.asarray(depth_f16, dtype=np.float32))
    if turn is not None:
        d = augment.warp_depth(d, *turn)
    return d * DEPTH_SCALE


def pose_loss(pred, target, beta, lam, t_mean=T_MEAN_T, t_std=T_STD_T):
    """t_mean, t_std: the model's translation normalisation (translation_norm), net.py's by default."""
    r_p, r_t = pred[..., :9], target[..., :9]
    t_p = (pred[..., 9:] - t_mean) / t_std
    t_t = (target[..., 9:] - t_mean) / t_std
    m = r_p.reshape(r_p.shape[:-1] + (3, 3))
    eye = torch.eye(3)
    orth = ((m @ m.transpose(-1, -2) - eye) ** 2).sum(dim=(-1, -2))
    return (t_p - t_t).abs().mean() + beta * (r_p - r_t).abs().mean() + lam * orth.mean()


class FrameModel(nn.Module):
    """Backbone(s) + per-frame head."""

    def __init__(self, modality, head_width=12, arch="v1"):
        super().__init__()
        self.modality = modality
        self.rgb = RGBBackbone(arch=arch)
        self.depth = DepthBackbone() if modality == "fused" else None
        feats = self.rgb.features + (self.depth.features if self.depth else 0)
        self.head = FrameHead(feats, width=head_width)

    def features(self, rgb_pooled, depth):
        f = self.rgb.forward_pooled(rgb_pooled)
        if self.depth is not None:
            f = torch.cat([f, self.depth(depth)], dim=1)
        return f

    def forward(self, rgb_pooled, depth):
        return self.head(self.features(rgb_pooled, depth))


def set_translation_norm(model, mean, std):
    """Sets a frame model's translation normalisation (t = raw * std + mean, inside the graph:
    the Denorm buffers of its head, saved with its weights) instead of net.py's T_MEAN, T_STD."""
    d = model.head.denorm
    with torch.no_grad():
        d.shift[9:] = torch.tensor(mean, dtype=d.shift.dtype)
        d.scale[9:] = torch.tensor(std, dtype=d.scale.dtype)


def translation_norm(frame_head):
    """(mean, std) of a frame head's translation normalisation, as float32 tensors [3]."""
    return frame_head.denorm.shift[9:].detach().clone(), frame_head.denorm.scale[9:].detach().clone()


def predict_frames(model, ds, idx, batch=64):
    model.eval()
    out = []
    with torch.no_grad():
        for s in range(0, len(idx), batch):
            b = idx[s : s + batch]
            out.append(model(rgb_input(ds.rgb[b]), depth_input(ds.depth[b])).numpy())
    return np.concatenate(out)


def cosine_lr(opt, base, step, total, warmup):
    lr = base * min(1.0, (step + 1) / warmup) * 0.5 * (1 + math.cos(math.pi * min(1.0, step / total)))
    for g in opt.param_groups:
        g["lr"] = lr
    return lr


CHECKPOINT = "checkpoint.pt"
# arguments that may change between a stopped run and its continuation
RESUMABLE_CHANGES = {"stop_after"}


def checkpoint_args(a):
    return {k: v for k, v in vars(a).items() if k not in RESUMABLE_CHANGES}


def save_checkpoint(a, state):
    """Everything a run needs to go on after this epoch as if it had never stopped (weights,
    optimiser, both random generators, step, log), written whole or not at all."""
    path = os.path.join(a.out, CHECKPOINT)
    torch.save({"args": checkpoint_args(a), **state}, path + ".part")
    os.replace(path + ".part", path)


def load_checkpoint(a):
    """The checkpoint of a stopped run of these same arguments in --out, or None. A checkpoint
    of other arguments is refused (naming them) rather than silently restarted or mixed."""
    path = os.path.join(a.out, CHECKPOINT)
    if not os.path.exists(path):
        return None
    ckpt = torch.load(path, weights_only=False)
    want = checkpoint_args(a)
    diff = {k: (ckpt["args"].get(k), v) for k, v in want.items() if ckpt["args"].get(k) != v}
    if diff:
        raise SystemExit(f"[train] {path} is of a run with other arguments (found, given): {diff}; "
                         "remove it to start afresh")
    return ckpt


def train_frame(a):
    seed_everything(a.seed)
    train, ev = Dataset(a.data), Dataset(a.eval)
    camera = augment.Camera(train.camera)
    model = FrameModel(a.modality, head_width=a.head_width, arch=a.arch)
    if a.resume:
        # a fresh schedule from every weight of an earlier run of the same model (a warm restart)
        model.load_state_dict(torch.load(os.path.join(a.resume, "model.pt")))
    elif a.init:
        state = torch.load(os.path.join(a.init, "model.pt"))
        own = model.state_dict()
        # the RGB backbone of an RGB-only run starts the fused one
        own.update({k: v for k, v in state.items() if k.startswith("rgb.")})
        model.load_state_dict(own)
    if a.t_mean is not None or a.t_std is not None:
        if a.t_mean is None or a.t_std is None:
            raise SystemExit("--t-mean and --t-std go together")
        set_translation_norm(model, a.t_mean, a.t_std)
    t_norm = translation_norm(model.head)
    opt = torch.optim.AdamW(model.parameters(), lr=a.lr, weight_decay=1e-4)
    n = len(train)
    steps_per_epoch = n // a.batch
    total = steps_per_epoch * a.epochs
    rng = np.random.default_rng(a.seed)
    eval_idx = np.arange(len(ev))[:: max(1, len(ev) // 1500)]
    log = []
    step = 0
    first = 0
    ckpt = load_checkpoint(a)
    if ckpt is not None:
        model.load_state_dict(ckpt["model"])
        opt.load_state_dict(ckpt["opt"])
        rng.bit_generator.state = ckpt["rng"]
        torch.set_rng_state(ckpt["torch_rng"])
        first, step, log = ckpt["epoch"], ckpt["step"], ckpt["log"]
        print(f"[train] {a.out}: continuing after epoch {first} of {a.epochs} (checkpoint.pt)", flush=True)
    for epoch in range(first, a.stop_after or a.epochs):
        model.train()
        t0 = time.time()
        perm = rng.permutation(n)
        run = 0.0
        for s in range(steps_per_epoch):
            b = np.sort(perm[s * a.batch : (s + 1) * a.batch])
            gain = torch.from_numpy(rng.uniform(0.8, 1.2, len(b)).astype(np.float32))
            y = train.pose[b]
            turn = None
            if a.roll_deg > 0 or a.tilt_deg > 0:
                # the frame as a camera turned about its optical centre saw it (augment.py)
                q = augment.sample_rotations(rng, len(b), a.roll_deg, a.tilt_deg, a.turn_prob)
                y = augment.rotate_pose12(y, q)
                turn = (q, camera)
            x = rgb_input(train.rgb[b], gain, turn)
            d = depth_input(train.depth[b], turn)
            y = torch.from_numpy(y)
            lr = cosine_lr(opt, a.lr, step, total, warmup=steps_per_epoch // 2)
            loss = pose_loss(model(x, d), y, a.beta, a.lam, *t_norm)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            nn.utils.clip_grad_norm_(model.parameters(), 1.0)
            opt.step()
            run += loss.item()
            step += 1
        pred = predict_frames(model, ev, eval_idx)
        m = geometry.summary(pred, ev.pose[eval_idx])
        m.update(epoch=epoch + 1, loss=run / steps_per_epoch, lr=lr, seconds=time.time() - t0)
        log.append(m)
        print(json.dumps({k: (round(v, 4) if isinstance(v, float) else v) for k, v in m.items()}), flush=True)
        os.makedirs(a.out, exist_ok=True)
        torch.save(model.state_dict(), os.path.join(a.out, "model.pt"))
        save_checkpoint(a, {"epoch": epoch + 1, "step": step, "model": model.state_dict(), "opt": opt.state_dict(),
                            "rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state(), "log": log})
    with open(os.path.join(a.out, "train.json"), "w") as f:
        translation = {"mean_m": [float(v) for v in t_norm[0]], "std_m": [float(v) for v in t_norm[1]]}
        json.dump({"args": vars(a), "translation": translation, "log": log}, f, indent=1)
    if (a.stop_after or a.epochs) >= a.epochs:
        # the schedule is finished: train.json says so, and a stopped run's checkpoint is kept
        if os.path.exists(os.path.join(a.out, CHECKPOINT)):
            os.remove(os.path.join(a.out, CHECKPOINT))


def sequence_features(model, ds, turns=None):
    """Frozen features and per-frame targets of every sequence: list of ([T,F], [T,12]).
    turns: one camera rotation per sequence (augment.py), held for the whole sequence."""
    out = []
    model.eval()
    with torch.no_grad():
        for i, g in enumerate(ds.sequences):
            idx = np.arange(g["start"], g["start"] + g["length"])
            y = ds.pose[idx]
            turn = None
            if turns is not None:
                q = np.repeat(turns[i : i + 1], len(idx), axis=0)
                y = augment.rotate_pose12(y, q)
                turn = (q, augment.Camera(ds.camera))
            f = model.features(rgb_input(ds.rgb[idx], turn=turn), depth_input(ds.depth[idx], turn))
            out.append((f, torch.from_numpy(y)))
    return out


def load_frame_model(path):
    with open(os.path.join(path, "train.json")) as f:
        args = json.load(f)["args"]
    m = FrameModel(args["modality"], head_width=args.get("head_width", 12), arch=args.get("arch", "v1"))
    m.load_state_dict(torch.load(os.path.join(path, "model.pt")))
    m.eval()
    return m


def evaluate_sequences(rec, seqs, skip=5):
    rec.eval()
    preds, trues = [], []
    with torch.no_grad():
        for f, y in seqs:
            p = rec.sequence(f.unsqueeze(1))[:, 0]
            preds.append(p[skip:].numpy())
            trues.append(y[skip:].numpy())
    return geometry.summary(np.concatenate(preds), np.concatenate(trues))


def train_lstm(a):
    seed_everything(a.seed)
    frame = load_frame_model(a.frame)
    for p in frame.parameters():
        p.requires_grad_(False)
    train = Dataset(a.data)
    train_seqs = sequence_features(frame, train)
    # copies of every training sequence as turned cameras saw them: frames the frame model has
    # not learnt by heart, so the LSTM sees per-frame errors like those of new data
    rng_turn = np.random.default_rng(a.seed + 1000)
    for k in range(a.turn_copies):
        turns = augment.sample_rotations(rng_turn, len(train.sequences), a.roll_deg, a.tilt_deg, 1.0)
        train_seqs += sequence_features(frame, train, turns)
        print(f"turned copy {k + 1}/{a.turn_copies} of {len(train.sequences)} sequences", flush=True)
    eval_seqs = sequence_features(frame, Dataset(a.eval))
    feats = train_seqs[0][0].shape[1]
    rec = Recurrent(feats, frame.head, hidden=a.hidden)
    # the LSTM's correction is scaled like the frame head's output (its translation normalisation)
    t_norm = translation_norm(frame.head)
    with torch.no_grad():
        rec.scale.copy_(frame.head.denorm.scale)
    params = [p for n, p in rec.named_parameters() if not n.startswith("frame_head.")]
    opt = torch.optim.AdamW(params, lr=a.lr, weight_decay=1e-4)
    rng = np.random.default_rng(a.seed)
    total = a.epochs * (len(train_seqs) // a.batch)
    log, step = [], 0
    for epoch in range(a.epochs):
        rec.train()
        rec.frame_head.eval()
        t0 = time.time()
        perm = rng.permutation(len(train_seqs))
        run = 0.0
        nb = len(train_seqs) // a.batch
        for s in range(nb):
            L = int(rng.integers(a.min_window, a.window + 1))
            fs, ys = [], []
            for j in perm[s * a.batch : (s + 1) * a.batch]:
                f, y = train_seqs[j]
                o = int(rng.integers(0, len(f) - L + 1))
                fs.append(f[o : o + L])
                ys.append(y[o : o + L])
            f = torch.stack(fs, dim=1)
            f = f + a.feature_noise * torch.randn_like(f) * f.std()
            y = torch.stack(ys, dim=1)
            cosine_lr(opt, a.lr, step, total, warmup=10)
            loss = pose_loss(rec.sequence(f), y, a.beta, a.lam, *t_norm)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            nn.utils.clip_grad_norm_(params, 1.0)
            opt.step()
            run += loss.item()
            step += 1
        if (epoch + 1) % 5 == 0 or epoch + 1 == a.epochs:
            m = evaluate_sequences(rec, eval_seqs)
            m.update(epoch=epoch + 1, loss=run / max(1, nb), seconds=time.time() - t0)
            log.append(m)
            print(json.dumps({k: (round(v, 4) if isinstance(v, float) else v) for k, v in m.items()}), flush=True)
    os.makedirs(a.out, exist_ok=True)
    torch.save(rec.state_dict(), os.path.join(a.out, "model.pt"))
    with open(os.path.join(a.out, "train.json"), "w") as f:
        json.dump({"args": vars(a), "features": feats, "log": log}, f, indent=1)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="stage", required=True)
    f = sub.add_parser("frame", help="backbone(s) + per-frame head")
    f.add_argument("--modality", choices=["rgb", "fused"], required=True)
    f.add_argument("--init", help="run folder whose RGB backbone starts this one")
    f.add_argument("--resume", help="run folder (same modality and arch) whose weights all start this one")
    f.add_argument("--epochs", type=int, default=30)
    f.add_argument("--stop-after", type=int, help="stop after this many epochs of the --epochs schedule")
    f.add_argument("--batch", type=int, default=32)
    f.add_argument("--lr", type=float, default=2e-3)
    f.add_argument("--arch", choices=RGBBackbone.ARCHS, default="v1", help="RGB backbone layers (net.py)")
    f.add_argument("--head-width", type=int, default=12, help="CaDNET's trick: a wider output, first 12 used")
    f.add_argument("--roll-deg", type=float, default=0.0, help="augmentation: camera roll up to +- this (augment.py)")
    f.add_argument("--tilt-deg", type=float, default=0.0, help="augmentation: camera pan and tilt up to +- this")
    f.add_argument("--turn-prob", type=float, default=0.75, help="share of frames turned when augmenting")
    f.add_argument("--t-mean", type=float, nargs=3, metavar=("X", "Y", "Z"),
                   help="translation normalisation mean, m (default net.py's T_MEAN, the mock-up's envelope)")
    f.add_argument("--t-std", type=float, nargs=3, metavar=("X", "Y", "Z"),
                   help="translation normalisation std, m (default net.py's T_STD)")
    r = sub.add_parser("lstm", help="LSTM over frozen features")
    r.add_argument("--frame", required=True, help="run folder of the frame model")
    r.add_argument("--epochs", type=int, default=150)
    r.add_argument("--batch", type=int, default=16)
    r.add_argument("--lr", type=float, default=2e-3)
    r.add_argument("--hidden", type=int, default=128)
    r.add_argument("--window", type=int, default=40)
    r.add_argument("--min-window", type=int, default=16)
    r.add_argument("--feature-noise", type=float, default=0.05)
    r.add_argument("--turn-copies", type=int, default=0, help="turned copies of the training sequences")
    r.add_argument("--roll-deg", type=float, default=10.0, help="their camera roll, up to +- this")
    r.add_argument("--tilt-deg", type=float, default=1.0, help="their camera pan and tilt, up to +- this")
    for s in (f, r):
        s.add_argument("--data", required=True)
        s.add_argument("--eval", required=True)
        s.add_argument("--out", required=True)
        s.add_argument("--seed", type=int, default=1)
        s.add_argument("--beta", type=float, default=1.0)
        s.add_argument("--lam", type=float, default=0.1)
        s.add_argument("--threads", type=int, default=2)
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    (train_frame if a.stage == "frame" else train_lstm)(a)


if __name__ == "__main__":
    main()
