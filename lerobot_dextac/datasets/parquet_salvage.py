"""Read the complete row groups of a parquet file whose footer was never written.

LeRobot 0.6.1's dataset writer keeps one ``pyarrow.parquet.ParquetWriter`` open across episodes and
writes one row group per saved episode; the footer (schema and row-group index) is written only when
the writer closes. A recording killed (``kill -9``, power cut) before that leaves a file pyarrow cannot
open although every saved episode's pages are on disk.

The pages carry their own headers (Thrift, decoded with fastparquet's reader), and the schema is
known from the dataset's ``meta/info.json``. :func:`salvage_row_groups` walks the page headers, groups
them into column chunks (each starts with a dictionary page: LeRobot writes with
``use_dictionary=True``), keeps every row group whose column chunks all hold the value count its row
count implies, and writes the footer a complete file would have had. A row group cut off by the kill is
left out.
"""

from __future__ import annotations

import io
from pathlib import Path

DICTIONARY_PAGE = 2  # parquet.thrift PageType
DATA_PAGE = 0
DATA_PAGE_V2 = 3
RLE = 3  # parquet.thrift Encoding of the definition/repetition levels pyarrow writes
LOGICAL_TYPE = 10  # SchemaElement.logicalType field id
INT_TYPE = 10  # LogicalType.INTEGER field id


class SalvageError(ValueError):
    """The file is not a footerless parquet file this module can read."""


def _leaf_multiplicities(schema) -> list[int | None]:
    """Values per row of each parquet leaf column (fixed-size lists multiply; variable lists: None)."""
    import pyarrow as pa

    out: list[int | None] = []

    def visit(t, m):
        if pa.types.is_struct(t):
            for field in t:
                visit(field.type, m)
        elif pa.types.is_fixed_size_list(t):
            visit(t.value_type, None if m is None else m * t.list_size)
        elif pa.types.is_list(t) or pa.types.is_large_list(t):
            visit(t.value_type, None)
        elif isinstance(t, pa.ExtensionType):
            visit(t.storage_type, m)
        else:
            out.append(m)

    for field in schema:
        visit(field.type, 1)
    return out


def _template_footer(schema):
    """The FileMetaData pyarrow writes for ``schema`` with LeRobot's writer settings (no rows)."""
    import pyarrow.parquet as pq

    from lerobot_dextac.extras import require

    require("fastparquet", "repair", "salvaging a parquet file written without its footer")
    from fastparquet.cencoding import from_buffer

    buf = io.BytesIO()
    pq.write_table(schema.empty_table(), buf, compression="snappy", use_dictionary=True)
    raw = buf.getvalue()
    length = int.from_bytes(raw[-8:-4], "little")
    footer = from_buffer(raw[-8 - length : -8], "FileMetaData")
    for element in footer.schema:
        logical = element.contents.get(LOGICAL_TYPE)
        if logical is not None and INT_TYPE in logical:
            # fastparquet writes Thrift ints as i32/i64 only, IntType.bitWidth is an i8. The converted
            # type (UINT_8, INT_16, ...) beside it says the same, and pyarrow reads it.
            del element.contents[LOGICAL_TYPE]
    return footer


def _pages(data: bytes) -> list[list[tuple[int, int, object]]]:
    """Column chunks as lists of (offset, header bytes, PageHeader), in file order, up to the first
    page that is cut off or unreadable."""
    import numpy as np
    from fastparquet.cencoding import NumpyIO, from_buffer

    # Zero padding: a header cut off by the kill then reads as a struct that stops early (Thrift's
    # STOP byte) instead of running past the buffer.
    reader = NumpyIO(np.frombuffer(data + b"\0" * 1024, dtype=np.uint8))
    chunks: list[list[tuple[int, int, object]]] = []
    pos = 4
    while pos < len(data):
        reader.seek(pos)
        try:
            header = from_buffer(reader, "PageHeader")
        except Exception:  # noqa: BLE001 - garbage where the next header should be: the file ends here
            break
        size = header.compressed_page_size
        header_len = reader.tell() - pos
        if header.type is None or size is None or size < 0 or pos + header_len + size > len(data):
            break
        if header.type == DICTIONARY_PAGE:
            chunks.append([])
        elif not chunks:
            raise SalvageError("the first page is not a dictionary page: not written by LeRobot's writer")
        chunks[-1].append((pos, header_len, header))
        pos += header_len + size
    return chunks


def _data_values(chunk) -> int:
    total = 0
    for _, _, h in chunk:
        if h.type == DATA_PAGE:
            total += h.data_page_header.num_values
        elif h.type == DATA_PAGE_V2:
            total += h.data_page_header_v2.num_values
    return total


def salvage_row_groups(path: str | Path, schema):
    """(table of every complete row group, number of row groups) of a footerless parquet file written
    with ``schema``; (None, 0) when not one row group is complete."""
    import pyarrow.parquet as pq
    from fastparquet import parquet_thrift as pt

    data = Path(path).read_bytes()
    if data[:4] != b"PAR1":
        raise SalvageError(f"{path} does not start with the parquet magic bytes")
    template = _template_footer(schema)
    columns = template.row_groups[0].columns
    mults = _leaf_multiplicities(schema)
    if len(mults) != len(columns):
        raise SalvageError(f"schema has {len(columns)} parquet leaf columns but {len(mults)} arrow leaves")
    if not any(mults):
        raise SalvageError("no fixed-size column to count rows by")
    chunks = _pages(data)
    k = len(columns)
    row_groups = []
    for r in range(len(chunks) // k):
        group = chunks[r * k : (r + 1) * k]
        values = [_data_values(c) for c in group]
        rows = {v // m for v, m in zip(values, mults, strict=True) if m}
        if len(rows) != 1:
            break
        n = rows.pop()
        if n == 0 or any(m and v != m * n for v, m in zip(values, mults, strict=True)):
            break  # a column chunk cut short: the kill came while this row group was written
        meta_columns = []
        for j, chunk in enumerate(group):
            t = columns[j].meta_data
            encodings = {RLE}
            for _, _, h in chunk:
                sub = {DICTIONARY_PAGE: h.dictionary_page_header, DATA_PAGE: h.data_page_header,
                       DATA_PAGE_V2: h.data_page_header_v2}.get(h.type)
                if sub is not None:
                    encodings.add(sub.encoding)
            md = pt.ColumnMetaData(
                type=t.type,
                encodings=sorted(encodings),
                path_in_schema=t.path_in_schema,
                codec=t.codec,
                num_values=values[j],
                total_uncompressed_size=sum(hl + h.uncompressed_page_size for _, hl, h in chunk),
                total_compressed_size=sum(hl + h.compressed_page_size for _, hl, h in chunk),
                data_page_offset=next(p for p, _, h in chunk if h.type != DICTIONARY_PAGE),
                dictionary_page_offset=chunk[0][0],
                i32list=[1, 4],  # type and codec are Thrift i32 fields
            )
            meta_columns.append(pt.ColumnChunk(file_offset=chunk[0][0], meta_data=md))
        row_groups.append(pt.RowGroup(
            columns=meta_columns, num_rows=n,
            total_byte_size=sum(c.meta_data.total_uncompressed_size for c in meta_columns)))
    if not row_groups:
        return None, 0
    last = row_groups[-1].columns[-1].meta_data
    end = last.dictionary_page_offset + last.total_compressed_size
    footer = pt.FileMetaData(
        version=template.version, schema=template.schema, num_rows=sum(g.num_rows for g in row_groups),
        row_groups=row_groups, key_value_metadata=template.key_value_metadata,
        created_by=template.created_by, i32list=[1])
    footer_bytes = bytes(footer.to_bytes())
    fixed = data[:end] + footer_bytes + len(footer_bytes).to_bytes(4, "little") + b"PAR1"
    return pq.read_table(io.BytesIO(fixed)), len(row_groups)


def lerobot_data_schema(features: dict):
    """The arrow schema LeRobot's writer gives a data file of a dataset with these (loaded) features."""
    import datasets
    from lerobot.datasets.feature_utils import get_hf_features_from_features

    hf = get_hf_features_from_features(features)
    return datasets.Dataset.from_dict({k: [] for k in hf}, features=hf).with_format("arrow")[:].schema
