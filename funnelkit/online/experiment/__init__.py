"""The experiment harness: batch evaluation (``evaluate``, ``runner``), its
results and statistics (``results``, ``stats``) and the paper's scenarios
(``scenario``)."""
