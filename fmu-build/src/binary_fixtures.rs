//! Small PE DLLs and Mach-O dylibs written byte by byte for the checker's tests: each holds
//! only the tables `portable` reads (machine, imports, exports, debug directory and sections;
//! CPU type, linked dylibs, minimum macOS, exported symbols, `__DWARF`), so a test can break
//! one rule at a time without a cross-build of the library. Layouts from the PE/COFF and
//! Mach-O format definitions in the `object` crate's `pe` and `macho` modules.

use object::{macho, pe};

/// Little-endian writes and later patches into a growing buffer.
#[derive(Default)]
struct Buffer(Vec<u8>);

impl Buffer {
    fn at(&self) -> u32 {
        u32::try_from(self.0.len()).expect("fixtures are small")
    }
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn u16(&mut self, v: u16) {
        self.0.extend(v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.0.extend(v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend(v.to_le_bytes());
    }
    fn bytes(&mut self, v: &[u8]) {
        self.0.extend(v);
    }
    /// `text` NUL-padded to `len` bytes (section and segment names).
    fn name(&mut self, text: &str, len: usize) {
        let mut field = vec![0; len];
        field[..text.len()].copy_from_slice(text.as_bytes());
        self.0.extend(field);
    }
    /// `text` and its NUL.
    fn c_str(&mut self, text: &str) {
        self.bytes(text.as_bytes());
        self.u8(0);
    }
    fn align(&mut self, to: usize) {
        while !self.0.len().is_multiple_of(to) {
            self.u8(0);
        }
    }
    fn pad_to(&mut self, offset: u32) {
        assert!(self.at() <= offset, "layout overflow");
        self.0.resize(offset as usize, 0);
    }
    fn patch_u32(&mut self, at: u32, v: u32) {
        let at = at as usize;
        self.0[at..at + 4].copy_from_slice(&v.to_le_bytes());
    }
    fn patch_u64(&mut self, at: u32, v: u64) {
        let at = at as usize;
        self.0[at..at + 8].copy_from_slice(&v.to_le_bytes());
    }
}

/// What a fixture DLL holds.
#[derive(Debug, Clone)]
pub struct Dll {
    /// `IMAGE_FILE_MACHINE_*`.
    pub machine: u16,
    /// Exported function names.
    pub exports: Vec<String>,
    /// `(DLL, functions imported from it)`.
    pub imports: Vec<(String, Vec<String>)>,
    /// A `.debug_info` section, as a MinGW build with `-g` leaves.
    pub debug_section: bool,
    /// A CodeView debug directory entry naming this PDB, as an MSVC-style link leaves.
    pub pdb: Option<String>,
}

/// The section's file offset and address (the same: one alignment for both).
const PE_DATA: u32 = 0x400;

impl Dll {
    /// A DLL that meets the Windows rule for `exports`: x86-64, importing from kernel32 and
    /// the UCRT's API sets only, no debug info.
    pub fn portable(exports: &[&str]) -> Self {
        Self {
            machine: pe::IMAGE_FILE_MACHINE_AMD64,
            exports: exports.iter().map(|s| (*s).to_owned()).collect(),
            imports: vec![
                ("KERNEL32.dll".into(), vec!["GetLastError".into()]),
                ("api-ms-win-crt-math-l1-1-0.dll".into(), vec!["exp".into()]),
            ],
            debug_section: false,
            pdb: None,
        }
    }

    /// The PE32+ image: DOS header, NT headers, one `.rdata` section with the export, import
    /// and debug directories (file offset = address), and `.debug_info` if asked.
    pub fn bytes(&self) -> Vec<u8> {
        let (data, directories) = self.rdata();
        let mut sections = vec![(".rdata", data)];
        if self.debug_section {
            // Longer than a header's 8 bytes: named "/4", offset 4 in the COFF string table.
            sections.push(("/4", vec![0; 16]));
        }

        let mut out = Buffer::default();
        out.u16(pe::IMAGE_DOS_SIGNATURE);
        out.pad_to(0x3c);
        out.u32(0x40); // e_lfanew
        out.u32(pe::IMAGE_NT_SIGNATURE);
        // IMAGE_FILE_HEADER
        out.u16(self.machine);
        out.u16(u16::try_from(sections.len()).expect("two at most"));
        out.u32(0);
        let symbol_table = out.at();
        out.u32(0); // PointerToSymbolTable, patched: no symbols, then the string table
        out.u32(0);
        out.u16(112 + 16 * 8); // SizeOfOptionalHeader: the fields below and 16 directories
        out.u16(pe::IMAGE_FILE_DLL | pe::IMAGE_FILE_EXECUTABLE_IMAGE);
        // IMAGE_OPTIONAL_HEADER64
        out.u16(pe::IMAGE_NT_OPTIONAL_HDR64_MAGIC);
        out.u8(14);
        out.u8(0);
        for _ in 0..5 {
            out.u32(0); // sizes of code and data, entry point, base of code
        }
        out.u64(0x1_8000_0000); // ImageBase
        out.u32(PE_DATA); // SectionAlignment
        out.u32(PE_DATA); // FileAlignment
        for v in [6, 0, 0, 0, 6, 0] {
            out.u16(v); // OS, image and subsystem versions
        }
        out.u32(0);
        let size_of_image = out.at();
        out.u32(0); // SizeOfImage, patched below
        out.u32(PE_DATA); // SizeOfHeaders
        out.u32(0);
        out.u16(pe::IMAGE_SUBSYSTEM_WINDOWS_GUI);
        out.u16(0);
        for _ in 0..4 {
            out.u64(0x1000); // stack and heap sizes
        }
        out.u32(0);
        out.u32(16); // NumberOfRvaAndSizes
        for index in 0..16 {
            let (address, size) = directories
                .iter()
                .find(|(i, _, _)| *i == index)
                .map_or((0, 0), |&(_, a, s)| (a, s));
            out.u32(address);
            out.u32(size);
        }
        // Section headers, then each section at the next multiple of PE_DATA.
        let mut offset = PE_DATA;
        let mut placed = Vec::new();
        for (name, data) in &sections {
            let len = u32::try_from(data.len()).expect("small");
            out.name(name, 8);
            out.u32(len); // VirtualSize
            out.u32(offset); // VirtualAddress
            out.u32(len); // SizeOfRawData
            out.u32(offset); // PointerToRawData
            out.u32(0);
            out.u32(0);
            out.u16(0);
            out.u16(0);
            out.u32(pe::IMAGE_SCN_CNT_INITIALIZED_DATA | pe::IMAGE_SCN_MEM_READ);
            placed.push(offset);
            offset += len.div_ceil(PE_DATA) * PE_DATA;
        }
        for ((_, data), at) in sections.iter().zip(placed) {
            out.pad_to(at);
            out.bytes(data);
        }
        out.pad_to(offset);
        out.patch_u32(size_of_image, offset);
        out.patch_u32(symbol_table, offset);
        let long_name = b".debug_info\0";
        out.u32(4 + u32::try_from(long_name.len()).expect("small"));
        out.bytes(long_name);
        out.0
    }

    /// `.rdata`'s bytes (at [`PE_DATA`]) and the data directories `(index, address, size)`
    /// that point into it.
    fn rdata(&self) -> (Vec<u8>, Vec<(usize, u32, u32)>) {
        let mut b = Buffer::default();
        let rva = |offset: u32| PE_DATA + offset;
        b.bytes(&[0xc3; 16]); // the code every export points at: `ret`
        let mut directories = Vec::new();

        // IMAGE_EXPORT_DIRECTORY, then its three arrays and the names.
        let export_dir = b.at();
        let n = u32::try_from(self.exports.len()).expect("small");
        b.u32(0);
        b.u32(0);
        b.u16(0);
        b.u16(0);
        let dll_name = b.at();
        b.u32(0); // Name, patched
        b.u32(1); // Base
        b.u32(n);
        b.u32(n);
        let arrays = b.at() + 12;
        b.u32(rva(arrays)); // AddressOfFunctions
        b.u32(rva(arrays + 4 * n)); // AddressOfNames
        b.u32(rva(arrays + 8 * n)); // AddressOfNameOrdinals
        for _ in 0..n {
            b.u32(rva(0));
        }
        let names = b.at();
        for _ in 0..n {
            b.u32(0);
        }
        for i in 0..n {
            b.u16(u16::try_from(i).expect("small"));
        }
        for (i, name) in (0..).zip(&self.exports) {
            b.patch_u32(names + 4 * i, rva(b.at()));
            b.c_str(name);
        }
        b.patch_u32(dll_name, rva(b.at()));
        b.c_str("hdd_servo_fmu.dll");
        directories.push((
            pe::IMAGE_DIRECTORY_ENTRY_EXPORT,
            rva(export_dir),
            b.at() - export_dir,
        ));

        // IMAGE_IMPORT_DESCRIPTORs (and the null one), then per DLL its name and one lookup
        // table, used as the address table too, of hint/name entries.
        b.align(8);
        let descriptors = b.at();
        let count = u32::try_from(self.imports.len()).expect("small");
        b.bytes(&vec![0; 20 * (self.imports.len() + 1)]);
        for (i, (dll, functions)) in (0..count).zip(&self.imports) {
            let descriptor = descriptors + 20 * i;
            b.patch_u32(descriptor + 12, rva(b.at()));
            b.c_str(dll);
            b.align(8);
            let thunks = b.at();
            b.patch_u32(descriptor, rva(thunks));
            b.patch_u32(descriptor + 16, rva(thunks));
            b.bytes(&vec![0; 8 * (functions.len() + 1)]);
            for (j, function) in (0..).zip(functions) {
                b.align(2);
                b.patch_u64(thunks + 8 * j, u64::from(rva(b.at())));
                b.u16(0); // hint
                b.c_str(function);
            }
        }
        directories.push((
            pe::IMAGE_DIRECTORY_ENTRY_IMPORT,
            rva(descriptors),
            20 * (count + 1),
        ));

        // IMAGE_DEBUG_DIRECTORY with a CodeView "RSDS" record (GUID, age, PDB path).
        if let Some(pdb) = &self.pdb {
            b.align(4);
            let debug_dir = b.at();
            let record = debug_dir + 28;
            let record_len = 4 + 16 + 4 + u32::try_from(pdb.len()).expect("small") + 1;
            b.u32(0);
            b.u32(0);
            b.u16(0);
            b.u16(0);
            b.u32(pe::IMAGE_DEBUG_TYPE_CODEVIEW);
            b.u32(record_len);
            b.u32(rva(record)); // AddressOfRawData
            b.u32(rva(record)); // PointerToRawData (file offset = address)
            b.bytes(b"RSDS");
            b.bytes(&[0x11; 16]);
            b.u32(1);
            b.c_str(pdb);
            directories.push((pe::IMAGE_DIRECTORY_ENTRY_DEBUG, rva(debug_dir), 28));
        }
        (b.0, directories)
    }
}

/// How a fixture dylib states its minimum macOS.
#[derive(Debug, Clone, Copy)]
pub enum MinMacos {
    /// `LC_BUILD_VERSION` for `platform` (`PLATFORM_MACOS`, …), `(major, minor, patch)`.
    BuildVersion(u32, (u32, u32, u32)),
    /// The older `LC_VERSION_MIN_MACOSX`.
    VersionMin((u32, u32, u32)),
    /// Neither.
    Unstated,
}

/// What a fixture dylib holds.
#[derive(Debug, Clone)]
pub struct Dylib {
    /// `CPU_TYPE_X86_64` or `CPU_TYPE_ARM64`.
    pub cpu: u32,
    /// The `LC_LOAD_DYLIB` paths.
    pub dylibs: Vec<String>,
    pub min_macos: MinMacos,
    /// External defined symbols, as the symbol table spells them (`_fmi2DoStep` for C's
    /// `fmi2DoStep`).
    pub symbols: Vec<String>,
    /// A `__DWARF,__debug_info` section, as a link that kept its debug info has.
    pub dwarf: bool,
}

/// `major.minor.patch` as Mach-O encodes it (`xxxx.yy.zz` nibbles).
fn macho_version((major, minor, patch): (u32, u32, u32)) -> u32 {
    (major << 16) | (minor << 8) | patch
}

impl Dylib {
    /// A dylib for `cpu` that meets the macOS rule for the C functions `exports`: only
    /// libSystem, the Rust target's minimum macOS, no debug info.
    pub fn portable(cpu: u32, exports: &[&str]) -> Self {
        let min = if cpu == macho::CPU_TYPE_ARM64 {
            (11, 0, 0)
        } else {
            (10, 12, 0)
        };
        Self {
            cpu,
            dylibs: vec!["/usr/lib/libSystem.B.dylib".into()],
            min_macos: MinMacos::BuildVersion(macho::PLATFORM_MACOS, min),
            symbols: exports.iter().map(|s| format!("_{s}")).collect(),
            dwarf: false,
        }
    }

    /// The 64-bit little-endian `MH_DYLIB`: `__TEXT` (and `__DWARF`) segments, its own id,
    /// the linked dylibs, the minimum macOS, a symbol table with every symbol external and
    /// defined, and the `LC_DYSYMTAB` that says so.
    pub fn bytes(&self) -> Vec<u8> {
        let mut commands = Buffer::default();
        let mut count = 0;
        let mut section_offsets = Vec::new();
        let mut segment = |c: &mut Buffer, segname: &str, sectname: &str| {
            c.u32(macho::LC_SEGMENT_64);
            c.u32(72 + 80);
            c.name(segname, 16);
            for _ in 0..4 {
                c.u64(0); // vmaddr, vmsize, fileoff, filesize: not read
            }
            c.u32(5);
            c.u32(5);
            c.u32(1); // nsects
            c.u32(0);
            c.name(sectname, 16);
            c.name(segname, 16);
            c.u64(0);
            c.u64(16); // size
            section_offsets.push(c.at());
            c.u32(0); // offset, patched
            for _ in 0..7 {
                c.u32(0);
            }
        };
        segment(&mut commands, "__TEXT", "__text");
        count += 1;
        if self.dwarf {
            segment(&mut commands, "__DWARF", "__debug_info");
            count += 1;
        }
        let dylib = |c: &mut Buffer, cmd: u32, path: &str| {
            let len = (24 + path.len() + 1).next_multiple_of(8);
            c.u32(cmd);
            c.u32(u32::try_from(len).expect("small"));
            c.u32(24); // the name's offset in the command
            c.u32(2);
            c.u32(0x1_0000);
            c.u32(0x1_0000);
            c.c_str(path);
            c.align(8);
        };
        dylib(
            &mut commands,
            macho::LC_ID_DYLIB,
            "@rpath/libhdd_servo_fmu.dylib",
        );
        count += 1;
        for path in &self.dylibs {
            dylib(&mut commands, macho::LC_LOAD_DYLIB, path);
            count += 1;
        }
        match self.min_macos {
            MinMacos::BuildVersion(platform, min) => {
                commands.u32(macho::LC_BUILD_VERSION);
                commands.u32(24);
                commands.u32(platform);
                commands.u32(macho_version(min));
                commands.u32(macho_version((14, 0, 0))); // sdk
                commands.u32(0); // ntools
                count += 1;
            }
            MinMacos::VersionMin(min) => {
                commands.u32(macho::LC_VERSION_MIN_MACOSX);
                commands.u32(16);
                commands.u32(macho_version(min));
                commands.u32(macho_version((14, 0, 0)));
                count += 1;
            }
            MinMacos::Unstated => {}
        }
        let symtab = commands.at();
        commands.u32(macho::LC_SYMTAB);
        commands.u32(24);
        for _ in 0..4 {
            commands.u32(0); // symoff, nsyms, stroff, strsize: patched
        }
        let nsyms = u32::try_from(self.symbols.len()).expect("small");
        commands.u32(macho::LC_DYSYMTAB);
        commands.u32(80);
        for v in [0, 0, 0, nsyms, nsyms, 0] {
            commands.u32(v); // locals, external defined, undefined: (first, count)
        }
        for _ in 0..12 {
            commands.u32(0);
        }
        count += 2;

        let header = 32;
        let mut out = Buffer::default();
        out.u32(macho::MH_MAGIC_64);
        out.u32(self.cpu);
        out.u32(if self.cpu == macho::CPU_TYPE_X86_64 {
            macho::CPU_SUBTYPE_X86_64_ALL
        } else {
            macho::CPU_SUBTYPE_ARM64_ALL
        });
        out.u32(macho::MH_DYLIB);
        out.u32(count);
        out.u32(commands.at());
        out.u32(macho::MH_DYLDLINK | macho::MH_TWOLEVEL);
        out.u32(0);
        let base = out.at();
        assert_eq!(base, header);
        out.bytes(&commands.0);
        // Section contents, the symbols (nlist_64) and their strings.
        for at in section_offsets {
            out.align(16);
            let offset = out.at();
            out.patch_u32(base + at, offset);
            out.bytes(&[0; 16]);
        }
        out.align(8);
        let symoff = out.at();
        let mut strings = Buffer::default();
        strings.bytes(b" \0");
        for symbol in &self.symbols {
            out.u32(strings.at());
            strings.c_str(symbol);
            out.u8(macho::N_SECT | macho::N_EXT);
            out.u8(1); // the __text section
            out.u16(0);
            out.u64(0);
        }
        let stroff = out.at();
        out.bytes(&strings.0);
        for (i, v) in [symoff, nsyms, stroff, strings.at()]
            .into_iter()
            .enumerate()
        {
            out.patch_u32(base + symtab + 8 + 4 * i as u32, v);
        }
        out.0
    }
}

/// A universal ("fat") file of `slices` (each `(cpu, thin Mach-O bytes)`), each slice at a
/// 4 KiB boundary; the fat header is big-endian.
pub fn universal(slices: &[(u32, Vec<u8>)]) -> Vec<u8> {
    const ALIGN: u32 = 12;
    let mut out = Vec::new();
    out.extend(macho::FAT_MAGIC.to_be_bytes());
    out.extend(u32::try_from(slices.len()).expect("small").to_be_bytes());
    let mut offset = 1 << ALIGN;
    let mut placed = Vec::new();
    for (cpu, data) in slices {
        let size = u32::try_from(data.len()).expect("small");
        let subtype = if *cpu == macho::CPU_TYPE_X86_64 {
            macho::CPU_SUBTYPE_X86_64_ALL
        } else {
            macho::CPU_SUBTYPE_ARM64_ALL
        };
        for v in [*cpu, subtype, offset, size, ALIGN] {
            out.extend(v.to_be_bytes());
        }
        placed.push(offset);
        offset = (offset + size).next_multiple_of(1 << ALIGN);
    }
    for ((_, data), at) in slices.iter().zip(placed) {
        out.resize(at as usize, 0);
        out.extend(data);
    }
    out
}
