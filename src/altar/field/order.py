"""Route orders of the rows of one cell (Fields2Cover's idea of a swath order, our construction).

Rows are indexed 0..n-1 across the cell. An order is a permutation; a turn between rows i and j
has a headland leg |i - j| row spacings long.
- boustrophedon: 0, 1, 2, ... (every turn jumps one row).
- skip:K (snake = skip:2): every turn jumps at least K rows. Rows are taken in blocks of 2K (the
  last block holds the remainder, 2K..4K-1 rows): within a block the order alternates between its
  two halves (b+K, b, b+K+1, b+1, ...), so the vehicle works the block on the way out and back
  without ever turning into a neighbouring row. The blocks' boundaries keep the ≥ K jump too.
"""

from __future__ import annotations

import itertools


def parse_pattern(text: str) -> tuple[str, int]:
    """'boustrophedon' → ('boustrophedon', 1); 'snake' → ('skip', 2); 'skip:K' → ('skip', K);
    'auto' → ('auto', 0). Raises ValueError naming the text."""
    t = text.strip().lower()
    if t == "boustrophedon":
        return "boustrophedon", 1
    if t == "snake":
        return "skip", 2
    if t == "auto":
        return "auto", 0
    if t.startswith("skip:"):
        try:
            k = int(t[5:])
        except ValueError:
            k = 0
        if k >= 1:
            return ("boustrophedon", 1) if k == 1 else ("skip", k)
    raise ValueError(f"pattern {text!r} is not boustrophedon, snake, skip:K (K ≥ 1) or auto")


def pattern_name(kind: str, k: int) -> str:
    if kind == "boustrophedon" or k == 1:
        return "boustrophedon"
    return "snake" if k == 2 else f"skip:{k}"


#: Depth-first search budget (nodes) per block before falling back to the construction.
SEARCH_BUDGET = 20_000
#: The search recurses once per row of the block: a larger block (a skip:K of K > 100, from a
#: working width far below the turning circle) goes to the construction, well inside Python's
#: recursion limit.
MAX_SEARCH_ROWS = 400


def _searched(start: int, size: int, k: int, prev: int | None) -> list[int] | None:
    """A path over the block whose steps are all ≥ k, shortest steps first (so turns stay as
    narrow as the pattern allows), or None when the search budget runs out."""
    if size > MAX_SEARCH_ROWS:
        return None
    rows = set(range(start, start + size))
    budget = [SEARCH_BUDGET]

    def dfs(path: list[int], left: set[int]) -> bool:
        if not left:
            return True
        budget[0] -= 1
        if budget[0] < 0:
            return False
        last = path[-1]
        for j in sorted(left, key=lambda r: (abs(r - last), r)):
            if abs(j - last) >= k:
                path.append(j)
                left.remove(j)
                if dfs(path, left):
                    return True
                left.add(j)
                path.pop()
        return False

    firsts = sorted(
        (r for r in rows if prev is None or abs(r - prev) >= k),
        key=lambda r: (abs(r - (start + k)), r),
    )
    for f in firsts:
        path = [f]
        if dfs(path, rows - {f}):
            return path
        if budget[0] < 0:
            return None
    return None


def _block_order(start: int, size: int) -> list[int]:
    """The rows start..start+size-1 (size ≥ 2K) interleaving the block's two halves, so every
    step is at least half the block: an even block upper half first (h, 0, h+1, 1, …, ending on
    the lower half), an odd one lower half first (0, h, 1, h+1, …, h-1)."""
    if size % 2 == 0:
        h = size // 2
        seq = [x for i in range(h) for x in (h + i, i)]
    else:
        h = (size + 1) // 2
        seq = [x for i in range(h - 1) for x in (i, h + i)] + [h - 1]
    return [start + x for x in seq]


def row_order(n: int, kind: str, k: int) -> list[int] | None:
    """The visiting order of n rows, or None when the pattern cannot keep every jump ≥ k
    (fewer than 2k rows: then every order has a short jump)."""
    if n <= 0:
        return []
    if kind == "boustrophedon" or k <= 1:
        return list(range(n))
    if n == 1:
        return [0]
    if n < 2 * k:
        return None
    order: list[int] = []
    b = 0
    while b < n:
        size = 2 * k if n - b >= 4 * k else n - b
        found = _searched(b, size, k, order[-1] if order else None)
        order += found if found is not None else _block_order(b, size)
        b += size
    return order


def min_jump(order: list[int]) -> int:
    """Smallest |i - j| between consecutive rows (0 for fewer than two rows)."""
    return min((abs(a - b) for a, b in itertools.pairwise(order)), default=0)
