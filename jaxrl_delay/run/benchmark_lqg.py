"""``python -m jaxrl_delay.run.benchmark_lqg``: the old name of :mod:`jaxrl_delay.run.lqg_reference`."""

import warnings

from .lqg_reference import main

if __name__ == "__main__":
    warnings.warn("python -m jaxrl_delay.run.benchmark_lqg is now python -m jaxrl_delay.run.lqg_reference",
                  DeprecationWarning, stacklevel=1)
    main()
