"""beast-tokenizer: BEAST, the B-spline Encoded Action Sequence Tokenizer, and policies built on it."""

from beast._arrays import NotFittedError
from beast.baselines import BinningTokenizer, FastTokenizer
from beast.interface import ActionTokenizer, load_tokenizer
from beast.normalization import RangeNormalizer
from beast.tokenizer import BeastConfig, BeastTokenizer, NumBasisSuggestion, suggest_num_basis

__version__ = "0.1.0"

__all__ = [
    "ActionTokenizer",
    "BeastConfig",
    "BeastTokenizer",
    "BinningTokenizer",
    "FastTokenizer",
    "NotFittedError",
    "NumBasisSuggestion",
    "RangeNormalizer",
    "__version__",
    "load_tokenizer",
    "suggest_num_basis",
]
