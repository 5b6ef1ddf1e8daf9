"""beast-tokenizer: BEAST, the B-spline Encoded Action Sequence Tokenizer, and policies built on it."""

from beast.baselines import BinningTokenizer, FastTokenizer
from beast.errors import NotFittedError
from beast.interface import ActionTokenizer, load_tokenizer
from beast.normalization import RangeNormalizer
from beast.suggest import NumBasisSuggestion, suggest_num_basis
from beast.tokenizer import BeastConfig, BeastTokenizer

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
