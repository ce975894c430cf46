"""The paper's human study (section 5): the analysis of judgments against the models, and
synthetic participants for testing it.

* :mod:`ppl_publicself.study.compare`: ``publicself compare judgments.csv --out comparison/``
  (:func:`compare_judgments`).
* :mod:`ppl_publicself.study.synthetic`: judgments drawn from a known model variant, labelled
  ``source = synthetic`` everywhere.

(The function is re-exported as ``compare_judgments``, not ``compare``, so that the name
``ppl_publicself.study.compare`` stays the module.)
"""

from .compare import COMPARISON_FILES, VARIANTS, Settings, Variant, read_judgments
from .compare import compare as compare_judgments
from .synthetic import judgments_from_curves, synthetic_judgments, write_judgments

__all__ = ["compare_judgments", "read_judgments", "Variant", "Settings", "VARIANTS", "COMPARISON_FILES",
           "synthetic_judgments", "judgments_from_curves", "write_judgments"]
