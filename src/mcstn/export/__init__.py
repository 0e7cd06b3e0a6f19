"""Export of the MCSTN network to ONNX and an onnxruntime inference path (optional extra
``onnx``: ``pip install mcstn[onnx]``)."""

from mcstn.export.onnx import (
    OnnxNetwork,
    PillarGraph,
    export_onnx,
    onnx_available,
    pillar_inputs,
)

__all__ = ["OnnxNetwork", "PillarGraph", "export_onnx", "onnx_available", "pillar_inputs"]
