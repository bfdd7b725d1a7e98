"""Where the FMU sources live in the repository."""
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FMU_SOURCES = ROOT / "fmus"
C_SOURCES = FMU_SOURCES / "c"
MODELS = ROOT / "src" / "armcosim" / "models"
