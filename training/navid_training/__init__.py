"""navid's offline training package: NoMaD-architecture networks in PyTorch with the same module
tree and state-dict names as the candle implementation in crates/navid_model."""
