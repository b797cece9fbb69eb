"""``python -m pcaimit.synthetic ROOT [--seed N]``: write the synthetic demonstrations."""

from pcaimit.synthetic.demonstrations import main

main()
