"""The shipped Pick Up Cup variants, one YAML file each (a package so that wheels include them)."""
