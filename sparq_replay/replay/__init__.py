"""The replay engine: the counterfactual stream, one cell (retrain + evaluate), the frontier over cells."""
