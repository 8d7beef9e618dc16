"""The system structures (``*.ssd``) and parameter sets (``*.ssv``) the scenarios run.

Data only: installed as package data so that a wheel install runs every scenario.
``SSP_DIR`` is this folder.
"""

from pathlib import Path

SSP_DIR = Path(__file__).resolve().parent
