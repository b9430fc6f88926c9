"""A small hash-consed expression DAG with memoized forward-mode differentiation.

The tuning-function law differentiates each stabilizing function to build the next one, so a
tree-based CAS (SymPy) expands the same subexpressions thousands of times and then has to
find them again by CSE. Here every node is unique (structural hashing), sums and products are
kept in a canonical form (constants folded, like terms and like factors merged), derivatives are
memoized per (node, variable) and are identically zero, without any work, for variables a node
does not depend on. The law's DAG then stays small and the C++ emitter writes each node once.
"""
import math
from fractions import Fraction


class Node:
    __slots__ = ("kind", "args", "value", "variables", "id", "__weakref__")

    # ---- arithmetic (operands: Node, int, float) ----
    def __add__(self, other):
        return add(self, other)

    __radd__ = __add__

    def __sub__(self, other):
        return add(self, mul(-1, other))

    def __rsub__(self, other):
        return add(other, mul(-1, self))

    def __mul__(self, other):
        return mul(self, other)

    __rmul__ = __mul__

    def __truediv__(self, other):
        return div(self, other)

    def __rtruediv__(self, other):
        return div(other, self)

    def __neg__(self):
        return mul(-1, self)

    def __pow__(self, exponent):
        if isinstance(exponent, int) and exponent >= 0:
            result = const(1)
            for _ in range(exponent):
                result = mul(result, self)
            return result
        raise ValueError("only non-negative integer powers")

    def __repr__(self):
        return f"Node({self.kind}, #{self.id})"


_table = {}
_counter = [0]


def _make(kind, args, value=None, variables=frozenset()):
    key = (kind, args, value)
    node = _table.get(key)
    if node is None:
        node = Node()
        node.kind, node.args, node.value, node.variables = kind, args, value, variables
        node.id = _counter[0]
        _counter[0] += 1
        _table[key] = node
    return node


def const(value):
    value = Fraction(value) if isinstance(value, int) else value
    if isinstance(value, float) and value.is_integer():
        value = Fraction(int(value))
    return _make("const", (), value)


def var(name):
    node = _make("var", (), name)
    node.variables = frozenset([node.id])
    return node


def _wrap(x):
    return x if isinstance(x, Node) else const(x)


def is_const(node, value=None):
    return node.kind == "const" and (value is None or node.value == value)


def _union(nodes):
    out = frozenset()
    for n in nodes:
        out |= n.variables
    return out


# Sum:  kind "add", args = ((coefficient, term), ...) sorted by term id, value = constant part.
# Product: kind "mul", args = ((factor, power), ...) sorted by factor id, value = coefficient.
def _as_terms(node):
    if node.kind == "const":
        return node.value, ()
    if node.kind == "add":
        return node.value, node.args
    if node.kind == "mul" and node.value != 1:
        return 0, ((node.value, _make_mul(1, node.args)),)
    return 0, ((Fraction(1), node),)


def add(a, b):
    a, b = _wrap(a), _wrap(b)
    ca, ta = _as_terms(a)
    cb, tb = _as_terms(b)
    terms = {}
    for coef, term in ta + tb:
        terms[term] = terms.get(term, 0) + coef
    items = tuple(sorted(((c, t) for t, c in terms.items() if c != 0), key=lambda ct: ct[1].id))
    constant = ca + cb
    if not items:
        return const(constant)
    if constant == 0 and len(items) == 1:
        coef, term = items[0]
        return mul(coef, term)
    return _make("add", items, constant, _union(t for _, t in items))


def _as_factors(node):
    if node.kind == "const":
        return node.value, ()
    if node.kind == "mul":
        return node.value, node.args
    return Fraction(1), ((node, 1),)


def _make_mul(coefficient, factors):
    if coefficient == 0:
        return const(0)
    if not factors:
        return const(coefficient)
    if coefficient == 1 and len(factors) == 1 and factors[0][1] == 1:
        return factors[0][0]
    return _make("mul", factors, coefficient, _union(f for f, _ in factors))


def mul(a, b):
    a, b = _wrap(a), _wrap(b)
    ca, fa = _as_factors(a)
    cb, fb = _as_factors(b)
    coefficient = ca * cb if not (isinstance(ca, float) or isinstance(cb, float)) else float(ca) * float(cb)
    if coefficient == 0:
        return const(0)
    powers = {}
    for factor, power in fa + fb:
        powers[factor] = powers.get(factor, 0) + power
    factors = tuple(sorted(((f, p) for f, p in powers.items() if p != 0), key=lambda fp: fp[0].id))
    return _make_mul(coefficient, factors)


def div(a, b):
    a, b = _wrap(a), _wrap(b)
    if is_const(b):
        return mul(a, Fraction(1) / b.value if not isinstance(b.value, float) else 1.0 / b.value)
    if is_const(a, 0):
        return a
    # a / b as a · b^-1: products of reciprocals then share and cancel.
    return mul(a, _reciprocal(b))


def _reciprocal(b):
    cb, fb = _as_factors(b)
    if cb != 1 and fb:
        return mul(Fraction(1) / cb if not isinstance(cb, float) else 1.0 / cb,
                   _make_mul(1, tuple((f, -p) for f, p in fb)))
    if fb:
        return _make_mul(1, tuple((f, -p) for f, p in fb))
    return const(Fraction(1) / cb)


def sqrt(a):
    a = _wrap(a)
    if is_const(a):
        return const(math.sqrt(a.value))
    return _make("sqrt", (a,), None, a.variables)


def _children(node):
    if node.kind == "add":
        return [t for _, t in node.args]
    if node.kind == "mul":
        return [f for f, _ in node.args]
    if node.kind == "sqrt":
        return [node.args[0]]
    return []


def topological_order(roots, keep=lambda node: True):
    """Nodes reachable from `roots` (through nodes satisfying keep), children first."""
    order, seen = [], set()
    stack = [(root, False) for root in reversed(roots)]
    while stack:  # iterative depth-first search: the law's DAG is deep
        node, expanded = stack.pop()
        if expanded:
            order.append(node)
            continue
        if node.id in seen or not keep(node):
            continue
        seen.add(node.id)
        stack.append((node, True))
        for child in reversed(_children(node)):
            if child.id not in seen:
                stack.append((child, False))
    return order


# ---- differentiation ----
_derivatives = {}


def diff(node, variable):
    """∂node/∂variable (variable: a var node), memoized."""
    node = _wrap(node)
    if variable.id not in node.variables:
        return const(0)
    key = (node.id, variable.id)
    cached = _derivatives.get(key)
    if cached is not None:
        return cached
    if node.kind == "var":
        result = const(1)
    elif node.kind == "add":
        result = const(0)
        for coef, term in node.args:
            result = add(result, mul(coef, diff(term, variable)))
    elif node.kind == "mul":
        result = const(0)
        for index, (factor, power) in enumerate(node.args):
            d = diff(factor, variable)
            if is_const(d, 0):
                continue
            others = tuple(fp for k, fp in enumerate(node.args) if k != index)
            if power != 1:
                others = others + ((factor, power - 1),)
                others = tuple(sorted(others, key=lambda fp: fp[0].id))
            rest = _make_mul(node.value * power, others) if others else const(node.value * power)
            result = add(result, mul(rest, d))
    elif node.kind == "sqrt":
        result = mul(Fraction(1, 2), div(diff(node.args[0], variable), node))
    else:
        raise TypeError(node.kind)
    _derivatives[key] = result
    return result


# ---- C++ emission ----
def _literal(value):
    if isinstance(value, Fraction):
        if value.denominator == 1:
            return f"{value.numerator}.0"
        return f"({value.numerator}.0/{value.denominator}.0)"
    return repr(float(value))


def emit(outputs, names, constant_variables=(), constant_array="k"):
    """C++ statements computing `outputs` (list of (target string, node)).

    names: {var node id: C++ expression}. Nodes that depend only on `constant_variables` (var
    nodes fixed for many evaluations, e.g. gains) are hoisted: computed by the returned
    constant_lines into constant_array[i], read from there by lines.
    Returns (lines, constant_lines, number of operations in lines)."""
    constant_ids = frozenset(v.id for v in constant_variables)
    order = topological_order([node for _, node in outputs])

    text = {}
    operations = [0]

    def power(base, p):
        if p == 1:
            return base
        operations[0] += p - 1
        return "*".join([base] * p)

    def render(node):
        if node.kind == "const":
            return _literal(node.value)
        if node.kind == "var":
            return names[node.id]
        if node.kind == "sqrt":
            operations[0] += 1
            return f"std::sqrt({text[node.args[0].id]})"
        if node.kind == "mul":
            factors = list(node.args)
            coefficient = node.value
            # A product's constant part (coefficient and constant factors) is one hoisted value.
            constant = [(f, p) for f, p in factors if is_constant(f)]
            if constant and len(constant) < len(factors) and (len(constant) > 1 or coefficient not in (1, -1) or constant[0][1] != 1):
                factors = [(f, p) for f, p in factors if not is_constant(f)]
                factors.insert(0, (hoist_product(coefficient, tuple(constant)), 1))
                coefficient = 1
            # Negative powers through one reciprocal per base: a division costs ~10 products.
            parts = [power(text[f.id] if isinstance(f, Node) else f, p) for f, p in factors if p > 0]
            parts += [power(reciprocal(f), -p) for f, p in factors if p < 0]
            sign = ""
            if coefficient == -1:
                sign, coefficient = "-", 1
            if coefficient != 1:
                parts.insert(0, _literal(coefficient))
            operations[0] += max(len(parts) - 1, 0)
            return sign + ("*".join(parts) if parts else "1.0")
        if node.kind == "add":
            pieces = []
            for coef, term in node.args:
                t = text[term.id]
                if coef == 1:
                    pieces.append(f"+ {t}")
                elif coef == -1:
                    pieces.append(f"- {t}")
                else:
                    operations[0] += 1
                    pieces.append(f"+ {_literal(coef)}*{t}")
            operations[0] += len(pieces) - 1 + (1 if node.value != 0 else 0)
            body = " ".join(pieces).lstrip("+ ")
            if body.startswith("- "):
                body = "-" + body[2:]
            if node.value != 0:
                body = f"{_literal(node.value)} {'- ' + body[1:] if body.startswith('-') else '+ ' + body}"
            return body
        raise TypeError(node.kind)

    lines, constant_lines = [], []
    count = 0
    reciprocals = {}
    hoisted = [0]
    current = [lines]

    def is_constant(node):
        return node.variables <= constant_ids and node.kind != "const"

    products = {}

    def hoist_product(coefficient, constant_factors):
        """Name (a string) of coefficient·Π constant factors, computed once in the constants."""
        key = (coefficient, tuple((f.id, p) for f, p in constant_factors))
        name = products.get(key)
        if name is None:
            saved = operations[0]  # constants are not part of the per-evaluation count
            parts = [power(text[f.id], p) for f, p in constant_factors if p > 0]
            parts += [power(reciprocal(f), -p) for f, p in constant_factors if p < 0]
            if coefficient != 1:
                parts.insert(0, _literal(coefficient))
            name = f"{constant_array}[{hoisted[0]}]"
            hoisted[0] += 1
            constant_lines.append(f"  {name} = {'*'.join(parts)};")
            products[key] = name
            operations[0] = saved
        return name

    def reciprocal(node):
        name = reciprocals.get(node.id)
        if name is None:
            operations[0] += 0 if is_constant(node) else 1
            if is_constant(node):
                name = f"{constant_array}[{hoisted[0]}]"
                hoisted[0] += 1
                constant_lines.append(f"  {name} = 1.0/{text[node.id]};")
            else:
                name = f"r{len(reciprocals)}"
                current[0].append(f"  const double {name} = 1.0/{text[node.id]};")
            reciprocals[node.id] = name
        return name

    for node in order:
        if node.kind == "const" or (node.kind == "var" and node.id not in constant_ids):
            text[node.id] = render(node)
            continue
        if node.kind == "var":  # a constant input: copied into the constants array
            name = f"{constant_array}[{hoisted[0]}]"
            hoisted[0] += 1
            constant_lines.append(f"  {name} = {names[node.id]};")
            text[node.id] = name
            continue
        before = operations[0]
        if is_constant(node):
            current[0] = constant_lines
            body = render(node)
            current[0] = lines
            operations[0] = before
            name = f"{constant_array}[{hoisted[0]}]"
            hoisted[0] += 1
            constant_lines.append(f"  {name} = {body};")
        else:
            name = f"t{count}"
            count += 1
            lines.append(f"  const double {name} = {render(node)};")
        text[node.id] = name
    for target, node in outputs:
        lines.append(f"  {target} = {text[node.id]};")
    return lines, constant_lines, operations[0], hoisted[0]


def gradient(root, variables):
    """[∂root/∂v for v in variables] by reverse mode (adjoints) over the DAG."""
    root = _wrap(root)
    wanted = frozenset(v.id for v in variables)
    order = topological_order([root], keep=lambda node: bool(node.variables & wanted))
    adjoint = {root.id: const(1)}

    def accumulate(node, contribution):
        if node.variables & wanted:
            previous = adjoint.get(node.id)
            adjoint[node.id] = contribution if previous is None else add(previous, contribution)

    for node in reversed(order):
        a = adjoint.get(node.id)
        if a is None or node.kind == "var":
            continue
        if node.kind == "add":
            for coef, term in node.args:
                accumulate(term, mul(coef, a))
        elif node.kind == "mul":
            for index, (factor, power) in enumerate(node.args):
                if not (factor.variables & wanted):
                    continue
                others = [fp for k, fp in enumerate(node.args) if k != index]
                if power != 1:
                    others.append((factor, power - 1))
                others.sort(key=lambda fp: fp[0].id)
                partial = _make_mul(node.value * power, tuple(others)) if others else const(node.value * power)
                accumulate(factor, mul(a, partial))
        elif node.kind == "sqrt":
            accumulate(node.args[0], mul(Fraction(1, 2), div(a, node)))
    return [adjoint.get(v.id, const(0)) for v in variables]
