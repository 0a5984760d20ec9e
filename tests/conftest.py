import sys
from pathlib import Path

# the shared test helpers (messages_examples, driver) live next to the tests
sys.path.insert(0, str(Path(__file__).parent))
