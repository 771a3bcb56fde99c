"""The latent linear dynamics models: shared pieces, the four models, and their files."""
from .codebook import Codebook
from .decoder import Decoder
from .dynamics import LinearDynamics
from .encoder import Encoder
from .latent_models import AD, AE, E2C, MODELS, VAD, LatentModel, build_model, default_config, make_model
from .loss import TERMS, loss_terms
from .storage import load_model, save_model

__all__ = ["AD", "AE", "Codebook", "Decoder", "E2C", "Encoder", "LatentModel", "LinearDynamics", "MODELS",
           "TERMS", "VAD", "build_model", "default_config", "load_model", "loss_terms", "make_model", "save_model"]
