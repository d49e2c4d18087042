"""A certifying process for the explorer: one request a line on stdin, one certificate a line on stdout.

``python -m exo_design.report._certify_worker`` reads JSON lines ``{"design": NAME_OR_PATH,
"overrides": [...]}``, certifies ``load_design(design, overrides)`` and answers one JSON line:
``{"certificate": <certificate JSON text>}`` or ``{"error": "<one line>"}``. Text in, text out (no
pickle): the explorer certifies in this second process while it simulates, on the second core,
without the two contending for one interpreter.
"""

from __future__ import annotations

import json
import sys
import warnings


def main() -> int:
    """Serve requests until stdin closes."""
    import numpy as np

    from ..design.certificate import certify
    from ..design.spec import load_design
    from ..errors import ExoDesignError

    for line in sys.stdin:
        try:
            req = json.loads(line)
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")
                cert = certify(load_design(str(req["design"]), [str(x) for x in req["overrides"]]))
            answer = {"certificate": cert.to_json()}
        except ExoDesignError as exc:
            answer = {"error": str(exc).splitlines()[0]}
        except (ValueError, KeyError, TypeError) as exc:
            answer = {"error": f"bad request: {type(exc).__name__}: {exc}"}
        sys.stdout.write(json.dumps(answer) + "\n")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
