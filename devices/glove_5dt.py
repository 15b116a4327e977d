"""Facts of the 5DT Data Glove 14 Ultra (`docs/glove-5dt.md`)."""

MODEL_14 = "5DT Data Glove 14 Ultra"
SENSORS_5DT14 = (
    "thumb_near", "thumb_far", "thumb_index", "index_near", "index_far", "index_middle", "middle_near",
    "middle_far", "middle_ring", "ring_near", "ring_far", "ring_little", "little_near", "little_far",
)
SENSOR_TARGET = {
    "thumb_near": "thumb_cmc_fe", "thumb_far": "thumb_ip_fe", "thumb_index": "thumb_cmc_abad",
    "index_near": "index_mcp_fe", "index_far": "index_pip_fe", "index_middle": "index_middle_abad",
    "middle_near": "middle_mcp_fe", "middle_far": "middle_pip_fe", "middle_ring": "middle_ring_abad",
    "ring_near": "ring_mcp_fe", "ring_far": "ring_pip_fe", "ring_little": "ring_little_abad",
    "little_near": "little_mcp_fe", "little_far": "little_pip_fe",
}
COUNTS_MAX = 4095
VENDOR_ID = 0x5D70
