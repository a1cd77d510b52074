"""The version of mskqp, for the files it writes (the package's metadata reads it from
here at build time, so that starting mskqp needs no metadata look-up)."""

__version__ = "0.1.0"
