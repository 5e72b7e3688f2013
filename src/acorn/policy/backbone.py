"""ResNet18 image backbone with frozen batch norm, laid out as torchvision's.

torchvision is not installed here (its wheels break beside this torch build), so the network is
written out. Module names follow torchvision's ``resnet18`` cut by ``IntermediateLayerGetter``
at ``layer4`` (``conv1``, ``bn1``, ``layer1``..``layer4``; no ``avgpool`` or ``fc``), so a
LeRobot state dict's ``model.backbone.*`` keys load unchanged. Weights start from torchvision's
random init (Kaiming-normal fan-out for convolutions, unit/zero batch norm); no pretrained
weights exist offline.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn


class FrozenBatchNorm2d(nn.Module):
    """Batch norm with fixed statistics and affine parameters (torchvision.ops.FrozenBatchNorm2d).

    All four tensors are buffers, so they are saved but never trained; ``eps`` is 1e-5 as in
    torchvision. Train mode changes nothing.
    """

    def __init__(self, num_features: int, eps: float = 1e-5) -> None:
        super().__init__()
        self.eps = eps
        self.register_buffer("weight", torch.ones(num_features))
        self.register_buffer("bias", torch.zeros(num_features))
        self.register_buffer("running_mean", torch.zeros(num_features))
        self.register_buffer("running_var", torch.ones(num_features))

    def _load_from_state_dict(self, state_dict, prefix, local_metadata, strict, missing_keys,  # type: ignore[no-untyped-def]
                              unexpected_keys, error_msgs):
        # torchvision drops the counter a trainable BatchNorm2d would carry; do the same.
        state_dict.pop(prefix + "num_batches_tracked", None)
        super()._load_from_state_dict(state_dict, prefix, local_metadata, strict, missing_keys,
                                      unexpected_keys, error_msgs)

    def forward(self, x: Tensor) -> Tensor:
        # Same operation order as torchvision, so results agree bit for bit.
        # (buffers registered at construction; torch types them as Tensor | Module)
        w = self.weight.reshape(1, -1, 1, 1)  # type: ignore[operator]
        b = self.bias.reshape(1, -1, 1, 1)  # type: ignore[operator]
        rv = self.running_var.reshape(1, -1, 1, 1)  # type: ignore[operator]
        rm = self.running_mean.reshape(1, -1, 1, 1)  # type: ignore[operator]
        scale = w * (rv + self.eps).rsqrt()
        bias = b - rm * scale
        return x * scale + bias


class BasicBlock(nn.Module):
    """torchvision's ResNet BasicBlock (two 3x3 convolutions and a skip)."""

    def __init__(self, inplanes: int, planes: int, stride: int = 1) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(inplanes, planes, 3, stride=stride, padding=1, bias=False)
        self.bn1 = FrozenBatchNorm2d(planes)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = nn.Conv2d(planes, planes, 3, stride=1, padding=1, bias=False)
        self.bn2 = FrozenBatchNorm2d(planes)
        self.downsample: nn.Module | None = None
        if stride != 1 or inplanes != planes:
            self.downsample = nn.Sequential(
                nn.Conv2d(inplanes, planes, 1, stride=stride, bias=False), FrozenBatchNorm2d(planes)
            )

    def forward(self, x: Tensor) -> Tensor:
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        result: Tensor = self.relu(out + identity)
        return result


class ResNet18Backbone(nn.Module):
    """ResNet18 up to ``layer4``: ``(B, 3, H, W) -> (B, 512, ceil(H/32), ceil(W/32))``.

    No dilation option: torchvision's BasicBlock refuses dilation > 1, so LeRobot's
    ``replace_final_stride_with_dilation`` cannot be true for resnet18 either.
    """

    out_channels = 512

    def __init__(self) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(3, 64, kernel_size=7, stride=2, padding=3, bias=False)
        self.bn1 = FrozenBatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(kernel_size=3, stride=2, padding=1)
        self.layer1 = nn.Sequential(BasicBlock(64, 64), BasicBlock(64, 64))
        self.layer2 = nn.Sequential(BasicBlock(64, 128, stride=2), BasicBlock(128, 128))
        self.layer3 = nn.Sequential(BasicBlock(128, 256, stride=2), BasicBlock(256, 256))
        self.layer4 = nn.Sequential(BasicBlock(256, 512, stride=2), BasicBlock(512, 512))
        for module in self.modules():
            if isinstance(module, nn.Conv2d):
                nn.init.kaiming_normal_(module.weight, mode="fan_out", nonlinearity="relu")

    def forward(self, x: Tensor) -> Tensor:
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))  # (B, 64, H/4, W/4)
        x = self.layer1(x)
        x = self.layer2(x)
        x = self.layer3(x)
        features: Tensor = self.layer4(x)  # (B, 512, H/32, W/32)
        return features
