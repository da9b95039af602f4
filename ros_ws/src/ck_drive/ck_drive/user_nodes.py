"""A user's own node classes in place of model nodes, for the ``composed`` executor.

A replacement is a :class:`~ck_contract.lockstep_node.LockstepNode` subclass that names the
role it replaces (``super().__init__("master", **node_kwargs)``) and publishes that role's
outputs in :meth:`~ck_contract.lockstep_node.LockstepNode.compute` (``ck_contract.wiring``
lists each role's inputs and outputs). :func:`check_node_classes` refuses a bad mapping before
any node starts; :func:`node_factory` builds the graph's nodes with the replacements in it.
An exception a replacement raises while it is built or while it computes a step stops the run
as a :class:`~ck_contract.lockstep_node.NodeFailure` naming the role and the class, so the bag
says why it is incomplete.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from ck_contract.errors import CkDriveError, ParameterError, raised_at
from ck_contract.lockstep_node import LockstepNode, NodeFailure

NodeClasses = Mapping[str, type]
"""Role (``plant``, ``injector``, ``dob``, ``master``, ``slave``) -> node class."""


def class_name(cls: type) -> str:
    """``module.QualifiedName`` of a class."""
    return f"{cls.__module__}.{cls.__qualname__}"


def check_node_classes(classes: NodeClasses, executor: str) -> None:
    """Raise :class:`ParameterError` unless every key is a model role and every value a
    LockstepNode subclass, and the executor is ``composed`` (the only one that hosts them)."""
    from ck_drive.graph import model_node_classes

    if not classes:
        return
    if executor != "composed":
        raise ParameterError(f"nodes of your own with executor {executor!r}; allowed: executor 'composed'")
    roles = tuple(model_node_classes())
    for role, cls in classes.items():
        if role not in roles:
            raise ParameterError(f"node role {role!r}; allowed: {', '.join(roles)}")
        if not (isinstance(cls, type) and issubclass(cls, LockstepNode)):
            raise ParameterError(f"node for role {role!r} = {cls!r}; allowed: a subclass of "
                                 "ck_contract.lockstep_node.LockstepNode")


def describe(classes: NodeClasses) -> str:
    """``role=module.Class`` pairs, comma-separated (recorded in the bag's metadata)."""
    return ",".join(f"{role}={class_name(cls)}" for role, cls in sorted(classes.items()))


def _guarded(node: LockstepNode, role: str, cls: type) -> LockstepNode:
    """``node`` whose ``compute`` turns any exception but a CkDriveError into a NodeFailure."""
    compute = node.compute

    def guarded_compute(k: int, inputs: dict[str, Any]) -> None:
        try:
            compute(k, inputs)
        except CkDriveError:
            raise
        except Exception as exc:
            raise NodeFailure(role, f"{class_name(cls)}.compute raised at step {k}: "
                                    f"{type(exc).__name__}: {exc} ({raised_at(exc)})") from exc

    node.compute = guarded_compute  # type: ignore[method-assign]
    return node


def _build(role: str, cls: type, node_kwargs: dict[str, Any]) -> LockstepNode:
    try:
        node = cls(**node_kwargs)
    except CkDriveError:
        raise
    except Exception as exc:
        raise NodeFailure(role, f"{class_name(cls)}() raised {type(exc).__name__}: {exc} ({raised_at(exc)})") from exc
    if node.role != role:
        node.destroy_node()
        raise NodeFailure(role, f"{class_name(cls)} names itself {node.role!r}; allowed: {role!r}")
    return _guarded(node, role, cls)


def node_factory(classes: NodeClasses) -> Callable[..., list[LockstepNode]]:
    """``make_nodes`` for :func:`ck_drive.graph.run_composed`: the model nodes but the ``external``
    roles, ``classes`` in place of theirs."""
    from ck_drive.graph import model_node_classes

    def make_nodes(external: Sequence[str] = (), **node_kwargs: Any) -> list[LockstepNode]:
        nodes: list[LockstepNode] = []
        try:
            for role, ours in model_node_classes().items():
                if role in external:
                    continue
                cls = classes.get(role)
                nodes.append(ours(**node_kwargs) if cls is None else _build(role, cls, node_kwargs))
        except BaseException:
            for node in nodes:
                node.destroy_node()
            raise
        return nodes

    return make_nodes
