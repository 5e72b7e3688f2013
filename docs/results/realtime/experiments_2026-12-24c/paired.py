# Paired success (the same seeds) between the arms of an `acorn bench realtime` output, McNemar exact p; usage: python paired.py OUTPUT
import re, sys
from math import comb
arms = {}
for line in open(sys.argv[1]):
    m = re.match(r"\s+(\S.*?) seed (\d+): (\w+),", line)
    if m: arms.setdefault(m.group(1), {})[int(m.group(2))] = m.group(3) == "success"
names = list(arms)
def mcnemar(b, c):
    n = b + c
    if n == 0: return 1.0
    k = min(b, c)
    return min(1.0, 2 * sum(comb(n, i) for i in range(k + 1)) / 2**n)
for i in range(len(names)):
    for j in range(i+1, len(names)):
        A, B = arms[names[i]], arms[names[j]]
        s = set(A) & set(B)
        b = sum(A[k] and not B[k] for k in s); c = sum(B[k] and not A[k] for k in s)
        print(f"{names[i]:28s} vs {names[j]:28s}: {sum(A[k] for k in s)}/{len(s)} vs {sum(B[k] for k in s)}/{len(s)}  discordant {b}/{c}  McNemar p {mcnemar(b,c):.3f}")
