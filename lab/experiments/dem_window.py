"""Window statistics of a `feeder dem` / `feeder calibrate` CSV, shared by the experiment scripts."""
import math


def block_stats(rows, key, blocks):
    """(mean, standard error of `blocks` block means, the block means) of column `key`."""
    x = [float(r[key]) for r in rows]
    n = len(x) // blocks
    means = [sum(x[i * n:(i + 1) * n]) / n for i in range(blocks)]
    mean = sum(x) / len(x)
    sd = math.sqrt(sum((q - mean) ** 2 for q in means) / (blocks - 1))
    return mean, sd / math.sqrt(blocks), means
