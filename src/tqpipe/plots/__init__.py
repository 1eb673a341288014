"""Figures. Each module draws one product's figures with the Agg backend."""

import matplotlib

matplotlib.use("Agg")
