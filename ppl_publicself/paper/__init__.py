"""The paper's reproduction: episode criteria and search, figures, claims report, simulated-observer study."""
