"""The flight network: CaDNET's shape (RGB CNN + depth CNN -> features -> LSTM -> 12 values),
sized for a flight CPU.

Stages, each exported as its own ONNX file with concrete shapes:
- RGBBackbone   rgb   [1,3,281,405] (normalised) -> rgb_features   [1,F_rgb]
- DepthBackbone depth [1,1,141,203] (normalised) -> depth_features [1,F_depth]
- Recurrent     features [1,F], h [1,1,H], c [1,1,H] -> pose12 [1,12], h_out, c_out

pose12 is DESIGN's head layout [r11 r21 r31 r12 r22 r32 r13 r23 r33 tX tY tZ] in metres.
The recurrent stage holds the per-frame head too: pose12 = frame_head(features) +
delta(LSTM state), so the LSTM starts from the per-frame estimate and learns to refine it
over time; "without LSTM" (the ablation) is the frame head alone.
"""

import torch
from torch import nn

RGB_SHAPE = (3, 281, 405)
DEPTH_SHAPE = (1, 141, 203)
# Normalisation the node applies before the backbones (recorded in the manifest).
RGB_MEAN, RGB_STD = 0.5, 0.25  # on u8 / 255, every channel
DEPTH_SCALE = 1.0 / 2.6  # metres -> input; 0 (no depth) stays 0
# Translation targets are normalised inside the graph: t = raw * T_STD + T_MEAN.
T_MEAN = (0.0, 0.0, 2.0)
T_STD = (0.06, 0.045, 0.35)


def conv_bn(cin, cout, k, s, p):
    return nn.Sequential(nn.Conv2d(cin, cout, k, s, p, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class RGBBackbone(nn.Module):
    """281x405 RGB -> features. A 2x2 average pool halves the work (the node does it while it
    normalises; see export.py); five stride-2 convolutions; a 1x1 squeeze keeps the spatial
    layout (where the target is) for the FC. About 72 MFLOP."""

    ARCHS = ("v1", "p4")

    def __init__(self, features=192, arch="v1"):
        super().__init__()
        self.pool = nn.AvgPool2d(2)
        if arch == "v1":
            self.convs = nn.Sequential(
                conv_bn(3, 16, 5, 2, 2),  # 140x202 -> 70x101
                conv_bn(16, 32, 3, 2, 1),  # 35x51
                conv_bn(32, 64, 3, 2, 1),  # 18x26
                conv_bn(64, 96, 3, 2, 1),  # 9x13
                conv_bn(96, 128, 3, 2, 1),  # 5x7
                nn.Conv2d(128, 32, 1),
                nn.ReLU(inplace=True),
            )
        elif arch == "p4":
            # layers tract runs well: a 4x4 stride-4 patch stem (no overlapping im2col on the
            # largest map, where tract's packing costs as much as the arithmetic) and wider later
            # layers (matrix products with m >= 64); about 53 MFLOP instead of 72
            self.convs = nn.Sequential(
                conv_bn(3, 32, 4, 4, 0),  # 140x202 -> 35x50
                conv_bn(32, 64, 3, 2, 1),  # 18x25
                conv_bn(64, 128, 3, 2, 1),  # 9x13
                conv_bn(128, 160, 3, 2, 1),  # 5x7
                nn.Conv2d(160, 32, 1),
                nn.ReLU(inplace=True),
            )
        else:
            raise ValueError(f"RGB backbone arch {arch!r}: not one of {self.ARCHS}")
        self.arch = arch
        self.fc = nn.Linear(32 * 5 * 7, features)
        self.features = features

    def forward_pooled(self, x):
        """From the 2x2-pooled image (training reads pooled data from its cache)."""
        return torch.relu(self.fc(torch.flatten(self.convs(x), 1)))

    def forward(self, x):
        return self.forward_pooled(self.pool(x))


class DepthBackbone(nn.Module):
    """141x203 depth -> features. A 2x2 max pool first (plenoptic depth is coarse; max keeps
    sparse valid pixels, which are all > 0, over the 0 of the holes), then four stride-2 3x3
    convolutions: about 10 MFLOP."""

    def __init__(self, features=96):
        super().__init__()
        self.pool = nn.MaxPool2d(2)
        self.convs = nn.Sequential(
            conv_bn(1, 16, 3, 2, 1),  # 70x101 -> 35x51
            conv_bn(16, 32, 3, 2, 1),  # 18x26
            conv_bn(32, 48, 3, 2, 1),  # 9x13
            conv_bn(48, 64, 3, 2, 1),  # 5x7
            nn.Conv2d(64, 24, 1),
            nn.ReLU(inplace=True),
        )
        self.fc = nn.Linear(24 * 5 * 7, features)
        self.features = features

    def forward(self, x):
        return torch.relu(self.fc(torch.flatten(self.convs(self.pool(x)), 1)))


class Denorm(nn.Module):
    """Raw 12 outputs -> rotation entries as they are, translation in metres."""

    def __init__(self):
        super().__init__()
        scale = torch.ones(12)
        shift = torch.zeros(12)
        scale[9:] = torch.tensor(T_STD)
        shift[9:] = torch.tensor(T_MEAN)
        self.register_buffer("scale", scale)
        self.register_buffer("shift", shift)

    def forward(self, x):
        return x * self.scale + self.shift


class FrameHead(nn.Module):
    """Per-frame regression from features (the CNN-only model of the ablation)."""

    def __init__(self, features, hidden=128, width=12):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(features, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, width))
        self.denorm = Denorm()

    def forward(self, f):
        return self.denorm(self.net(f)[:, :12])


class Recurrent(nn.Module):
    """One LSTM time step over frozen backbone features, refining the per-frame estimate."""

    def __init__(self, features, frame_head, hidden=128):
        super().__init__()
        self.frame_head = frame_head
        self.lstm = nn.LSTM(features + 12, hidden, num_layers=1, batch_first=False)
        self.delta = nn.Sequential(nn.Linear(hidden, 64), nn.ReLU(inplace=True), nn.Linear(64, 12))
        nn.init.zeros_(self.delta[2].weight)
        nn.init.zeros_(self.delta[2].bias)
        self.hidden = hidden
        self.register_buffer("scale", Denorm().scale.clone())

    def sequence(self, feats):
        """feats [T,B,F] -> pose12 [T,B,12] (training on whole sequences, state from zero)."""
        T, B, F = feats.shape
        base = self.frame_head(feats.reshape(T * B, F)).reshape(T, B, 12)
        y, _ = self.lstm(torch.cat([feats, base], dim=2))
        return base + self.delta(y) * self.scale

    def forward(self, features, h, c):
        """Node step: features [1,F], h, c [1,1,H] -> pose12 [1,12], h_out, c_out."""
        base = self.frame_head(features)
        y, (h2, c2) = self.lstm(torch.cat([features, base], dim=1).unsqueeze(0), (h, c))
        return base + self.delta(y[0]) * self.scale, h2, c2


def parameter_count(*modules):
    seen = set()
    n = 0
    for m in modules:
        for p in m.parameters():
            if id(p) not in seen:
                seen.add(id(p))
                n += p.numel()
    return n
