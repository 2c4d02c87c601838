"""fusion-review core: everything that runs without a screen."""
