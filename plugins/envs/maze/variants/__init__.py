"""The shipped maze variants, one YAML file each (a package so that wheels include them)."""
