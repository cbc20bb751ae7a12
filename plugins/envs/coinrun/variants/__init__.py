"""CoinRun variants shipped as YAML data (a package so that wheels include them)."""
