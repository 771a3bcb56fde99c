"""The latent linear dynamics models: shared pieces, the search, the four models, their files.

Nothing here imports from the modules above (training, tracking, control, evaluation).
"""
from .codebook import Codebook
from .config import CodebookConfig, ModelConfig, VariationalCodebookConfig, WorldSpec
from .decoder import Decoder
from .dynamics import LinearDynamics
from .encoder import Encoder
from .latent_models import AD, AE, E2C, MODELS, VAD, LatentModel, build_model, load_model, make_model
from .loss import TERMS, loss_terms
from .search import EMBED_SEARCH, SearchConfig, embed_search

__all__ = ["AD", "AE", "Codebook", "CodebookConfig", "Decoder", "E2C", "EMBED_SEARCH", "Encoder", "LatentModel",
           "LinearDynamics", "MODELS", "ModelConfig", "SearchConfig", "TERMS", "VAD", "VariationalCodebookConfig",
           "WorldSpec", "build_model", "embed_search", "load_model", "loss_terms", "make_model"]
