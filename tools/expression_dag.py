"""A small hash-consed expression DAG with memoized forward-mode differentiation.

The tuning-function law differentiates each stabilizing function to build the next one, so a
tree-based CAS (SymPy) expands the same subexpressions thousands of times and then has to
find them again by CSE. Here every node is unique (structural hashing), sums and products are
kept in a canonical form (constants folded, like terms and like factors merged), derivatives are
memoized per (node, variable) and are identically zero, without any work, for variables a node
does not depend on. The law's DAG then stays small and the C++ emitter writes each node once.
"""
import math
from collections import Counter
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


class _Emitter:
    """Writes C++ for a set of output nodes. Three passes:
    1. nodes that depend on the constant variables only go to `constant_lines` (into k[i]);
    2. every remaining product becomes a multiset of atoms (values available at run time:
       nodes, reciprocals, hoisted constants, literals) and the most frequent pair of atoms is
       extracted into a shared temporary, again and again (AD output multiplies the same few
       factors into hundreds of products);
    3. the remaining nodes are written in topological order, temporaries when first needed."""

    def __init__(self, names, constant_ids, constant_array):
        self.names, self.constant_ids, self.array = names, constant_ids, constant_array
        self.text, self.lines, self.constant_lines = {}, [], []
        self.hoisted, self.operations = 0, 0
        self.reciprocals, self.constant_products, self.pairs, self.pair_text = {}, {}, [], {}
        self.temporaries = 0

    def is_constant(self, node):
        return node.kind != "const" and node.variables <= self.constant_ids

    def new_constant(self, body):
        name = f"{self.array}[{self.hoisted}]"
        self.hoisted += 1
        self.constant_lines.append(f"  {name} = {body};")
        return name

    def new_temporary(self, prefix, body, count=True):
        name = f"{prefix}{self.temporaries}"
        self.temporaries += 1
        self.lines.append(f"  const double {name} = {body};")
        return name

    # ---- pass 1: constants ----
    def product_text(self, coefficient, factors):
        """coefficient · Π f^p from already-named factors (constants pass only)."""
        parts = [] if coefficient in (1, -1) else [_literal(coefficient)]
        for f, p in factors:
            base = self.text[f.id] if p > 0 else self.constant_reciprocal(f)
            parts += [base] * abs(p)
        body = "*".join(parts) if parts else "1.0"
        return ("-" if coefficient == -1 else "") + body

    def constant_reciprocal(self, node):
        name = self.reciprocals.get(node.id)
        if name is None:
            name = self.new_constant(f"1.0/{self.text[node.id]}")
            self.reciprocals[node.id] = name
        return name

    def sum_text(self, node):
        pieces = []
        for coef, term in node.args:
            t = self.text[term.id]
            if coef == 1:
                pieces.append(f"+ {t}")
            elif coef == -1:
                pieces.append(f"- {t}")
            else:
                pieces.append(f"+ {_literal(coef)}*{t}")
                self.operations += 1
        self.operations += len(pieces) - 1 + (1 if node.value != 0 else 0)
        body = " ".join(pieces)
        body = body[2:] if body.startswith("+ ") else "-" + body[2:]
        if node.value != 0:
            body = f"{_literal(node.value)} {'- ' + body[1:] if body.startswith('-') else '+ ' + body}"
        return body

    def emit_constant(self, node):
        if node.kind == "var":
            body = self.names[node.id]
        elif node.kind == "sqrt":
            body = f"std::sqrt({self.text[node.args[0].id]})"
        elif node.kind == "mul":
            body = self.product_text(node.value, node.args)
        else:
            saved = self.operations
            body = self.sum_text(node)
            self.operations = saved
        self.text[node.id] = self.new_constant(body)

    # ---- pass 2: products as atom multisets, shared pairs ----
    def atoms_of(self, node):
        constant = [(f, p) for f, p in node.args if self.is_constant(f)]
        sign, coefficient = 1, node.value
        if coefficient == -1 or (coefficient < 0 and not constant):
            sign, coefficient = -1, -coefficient
        atoms = Counter()
        if constant:
            key = (coefficient, tuple((f.id, p) for f, p in constant))
            name = self.constant_products.get(key)
            if name is None:
                name = self.new_constant(self.product_text(coefficient, constant))
                self.constant_products[key] = name
            atoms[("k", name)] += 1
        elif coefficient != 1:
            atoms[("lit", _literal(coefficient))] += 1
        for f, p in node.args:
            if not self.is_constant(f):
                atoms[("node" if p > 0 else "recip", f.id)] += abs(p)
        return sign, atoms

    def terms_of(self, node):
        """A sum as a multiset of (coefficient, term) atoms; its constant part stays apart."""
        terms = Counter()
        for coef, term in node.args:
            terms[("term", (_literal(coef), term.id))] += 1
        return terms

    def share_pairs(self, products, kind="pair"):
        """Greedily extracts the most frequent pair of atoms (kind "pair": a product of two,
        kind "sum": a sum of two weighted terms) until no pair repeats."""
        while True:
            counts = Counter()
            for atoms in products.values():
                keys = sorted(atoms)
                for i, a in enumerate(keys):
                    if atoms[a] >= 2:
                        counts[(a, a)] += 1
                    for b in keys[i + 1:]:
                        counts[(a, b)] += 1
            if not counts:
                return
            (a, b), frequency = max(counts.items(), key=lambda item: (item[1], item[0]))
            if frequency < 2:
                return
            pair = (kind, len(self.pairs))
            self.pairs.append((a, b))
            for atoms in products.values():
                if atoms[a] >= (2 if a == b else 1) and atoms[b] >= 1:
                    atoms[a] -= 1
                    atoms[b] -= 1
                    atoms[pair] += 1
                    for key in (a, b):
                        if atoms[key] == 0:
                            del atoms[key]

    # ---- pass 3: run-time code ----
    def atom_text(self, atom):
        kind, key = atom
        if kind in ("k", "lit"):
            return key
        if kind == "node":
            return self.text[key]
        if kind == "recip":
            name = self.reciprocals.get(key)
            if name is None:
                name = self.new_temporary("r", f"1.0/{self.text[key]}")
                self.reciprocals[key] = name
                self.operations += 1
            return name
        if kind == "term":
            return self.term_text(atom)
        name = self.pair_text.get(key)
        if name is None:
            a, b = self.pairs[key]
            if kind == "pair":
                name = self.new_temporary("p", f"{self.atom_text(a)}*{self.atom_text(b)}")
            else:
                name = self.new_temporary("s", self.join_terms([self.atom_text(a), self.atom_text(b)]))
            self.pair_text[key] = name
            self.operations += 1
        return name

    def term_text(self, atom):
        """A weighted term as '+ x', '- x' or '+ 2.0*x' (a shared sub-sum is '+ s')."""
        kind, key = atom
        if kind != "term":
            return f"+ {self.atom_text(atom)}"
        coefficient, term_id = key
        t = self.text[term_id]
        if coefficient == "1.0":
            return f"+ {t}"
        if coefficient == "-1.0":
            return f"- {t}"
        self.operations += 1
        return f"+ {coefficient}*{t}"

    @staticmethod
    def join_terms(pieces):
        pieces = [p if p.startswith(("+ ", "- ")) else f"+ {p}" for p in pieces]
        body = " ".join(pieces)
        return body[2:] if body.startswith("+ ") else "-" + body[2:]

    def run(self, outputs):
        order = topological_order([node for _, node in outputs])
        for node in order:  # pass 1
            if node.kind == "const":
                self.text[node.id] = _literal(node.value)
            elif node.kind == "var" and node.id not in self.constant_ids:
                self.text[node.id] = self.names[node.id]
            elif self.is_constant(node):
                self.emit_constant(node)
        products = {node.id: self.atoms_of(node) for node in order  # pass 2
                    if node.kind == "mul" and not self.is_constant(node)}
        self.share_pairs({key: atoms for key, (_, atoms) in products.items()})
        sums = {node.id: self.terms_of(node) for node in order
                if node.kind == "add" and not self.is_constant(node)}
        self.share_pairs(sums, kind="sum")
        for node in order:  # pass 3
            if node.id in self.text:
                continue
            if node.kind == "mul":
                sign, atoms = products[node.id]
                parts = [self.atom_text(atom) for atom in sorted(atoms) for _ in range(atoms[atom])]
                self.operations += max(len(parts) - 1, 0)
                body = ("-" if sign < 0 else "") + ("*".join(parts) if parts else "1.0")
            elif node.kind == "sqrt":
                self.operations += 1
                body = f"std::sqrt({self.text[node.args[0].id]})"
            else:
                terms = sums[node.id]
                pieces = [self.term_text(atom) if atom[0] == "term" else f"+ {self.atom_text(atom)}"
                          for atom in sorted(terms) for _ in range(terms[atom])]
                self.operations += len(pieces) - 1 + (1 if node.value != 0 else 0)
                body = self.join_terms(pieces)
                if node.value != 0:
                    body = f"{_literal(node.value)} {'- ' + body[1:] if body.startswith('-') else '+ ' + body}"
            self.text[node.id] = self.new_temporary("t", body)
        for target, node in outputs:
            self.lines.append(f"  {target} = {self.text[node.id]};")


def emit(outputs, names, constant_variables=(), constant_array="k"):
    """C++ statements computing `outputs` (list of (target string, node)).

    names: {var node id: C++ expression}. Nodes that depend only on `constant_variables` (var
    nodes fixed for many evaluations, e.g. gains) are hoisted into constant_array[i] by the
    returned constant_lines. Returns (lines, constant_lines, operations per evaluation,
    number of constants)."""
    emitter = _Emitter(names, frozenset(v.id for v in constant_variables), constant_array)
    emitter.run(outputs)
    return emitter.lines, emitter.constant_lines, emitter.operations, emitter.hoisted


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
