"""The monitor node: the post-move residual (``node``) and the estimate of the object's state (``object_state``)."""
