"""Messages (versioned JSON header + raw arrays, never pickle), zmq endpoints and an in-process twin."""
from .inproc import InProcActor, InProcHub, InProcLearner
from .messages import (CHANNEL_TOPICS, DTYPES, KINDS, MAX_ARRAY_BYTES, PROTOCOL_VERSION, ActorTransport,
                       LearnerTransport, Message, MessageError, check_finite, decode, encode)
from .security import ClientKeys, KeyPaths, ServerKeys, generate_keys
from .zmq_transport import (ActorEndpoint, InsecureBindError, LearnerEndpoint, ParamForwarder, PortInUseError,
                            TransportError, TransportTimeout, check_bind_policy)

__all__ = [
    "PROTOCOL_VERSION", "CHANNEL_TOPICS", "KINDS", "DTYPES", "MAX_ARRAY_BYTES", "Message", "MessageError",
    "encode", "decode", "check_finite", "LearnerTransport", "ActorTransport",
    "LearnerEndpoint", "ActorEndpoint", "ParamForwarder", "check_bind_policy", "TransportError",
    "InsecureBindError", "PortInUseError", "TransportTimeout",
    "generate_keys", "KeyPaths", "ServerKeys", "ClientKeys",
    "InProcHub", "InProcLearner", "InProcActor",
]
