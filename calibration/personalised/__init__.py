"""The subject's personalised hand model: hand frame, joint centres, centres of rotation put together, couplings."""
