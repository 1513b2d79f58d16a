"""Dataset adapters, registered by name in ``trav.registry.DATASETS`` (``folder``,
``kitti360``, ``rellis``, ``synthetic``); each module is imported when its adapter is built."""
