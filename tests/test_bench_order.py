"""The benchmark hands out network trials first (they are the long ones), keeping each group's order."""
from occnav.bench import longest_first


def test_networks_first_and_stable():
    names = ["none", "sconet", "occrwkv", "oracle", "oracle:recall=0.5", "none", "occrwkv", "pkg.mod:Mine"]
    tasks = [{"perception": n, "i": i} for i, n in enumerate(names)]
    order = [t["i"] for t in longest_first(tasks)]
    # networks (and a user's module, whose cost is unknown) first, in their original order
    assert order == [1, 2, 6, 7, 0, 3, 4, 5]
