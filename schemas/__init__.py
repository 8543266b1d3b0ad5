"""Codeless USD schema files of usd_skin_transfer (``SkinTransferAPI``), shipped as package data."""
