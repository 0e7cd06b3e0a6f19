"""The MCSTN network (design §2–§4): model, targets, decoding, loss and the model registry."""

from mcstn.model.decode import decode_peak, decode_predictions
from mcstn.model.flops import count_flops
from mcstn.model.loss import MCSTNLoss, focal_loss
from mcstn.model.network import MCSTN
from mcstn.model.registry import create_model, list_models, model_config, register_model
from mcstn.model.summary import parameter_breakdown, summary
from mcstn.model.targets import encode_targets

__all__ = [
    "MCSTN",
    "MCSTNLoss",
    "count_flops",
    "create_model",
    "decode_peak",
    "decode_predictions",
    "encode_targets",
    "focal_loss",
    "list_models",
    "model_config",
    "parameter_breakdown",
    "register_model",
    "summary",
]
